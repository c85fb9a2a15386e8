#include "net/tls.hpp"

#include <openssl/bn.h>
#include <openssl/ec.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/rand.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <system_error>

namespace capstack::server {
namespace {

namespace fs = std::filesystem;
namespace ssl = boost::asio::ssl;

template <class T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const { Free(p); }
};
using Key = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using Cert = std::unique_ptr<X509, Deleter<X509, X509_free>>;
using Bignum = std::unique_ptr<BIGNUM, Deleter<BIGNUM, BN_free>>;
using Extension = std::unique_ptr<X509_EXTENSION, Deleter<X509_EXTENSION, X509_EXTENSION_free>>;

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

// The oldest queued OpenSSL error as text (the queue is cleared).
std::string opensslError() {
  const unsigned long e = ERR_get_error();
  ERR_clear_error();
  if (e == 0) return "unknown OpenSSL error";
  char text[256];
  ERR_error_string_n(e, text, sizeof text);
  return text;
}

[[noreturn]] void fail(const std::string& what) { throw std::runtime_error(what + " (" + opensslError() + ")"); }

void requireReadable(const std::string& flag, const std::string& file) {
  if (file.empty()) throw std::runtime_error(flag + ": no file given");
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw std::runtime_error(flag + ": cannot read '" + file + "': no such file");
  File f(std::fopen(file.c_str(), "rb"));
  if (!f) throw std::runtime_error(flag + ": cannot read '" + file + "': " + std::system_category().message(errno));
}

Cert readCertificate(const std::string& file) {
  File f(std::fopen(file.c_str(), "rb"));
  if (!f) return nullptr;
  Cert cert(PEM_read_X509(f.get(), nullptr, nullptr, nullptr));
  ERR_clear_error();
  return cert;
}

void addExtension(X509* cert, X509V3_CTX* ctx, int nid, const std::string& value) {
  Extension ext(X509V3_EXT_conf_nid(nullptr, ctx, nid, value.c_str()));
  if (!ext || !X509_add_ext(cert, ext.get(), -1)) fail("self-signed certificate: extension '" + value + "'");
}

std::string hostName() {
  char name[256] = {};
  if (gethostname(name, sizeof name - 1) != 0) return {};
  return name;
}

void writeCertificate(const fs::path& cert_file, const fs::path& key_file, const std::vector<std::string>& hosts) {
  Key key(EVP_EC_gen("P-256"));
  if (!key) fail("self-signed certificate: cannot generate an EC P-256 key");
  Cert cert(X509_new());
  if (!cert || !X509_set_version(cert.get(), 2)) fail("self-signed certificate");
  unsigned char serial[16];
  if (RAND_bytes(serial, sizeof serial) != 1) fail("self-signed certificate: no random serial");
  serial[0] &= 0x7f;  // a positive serial number
  Bignum bn(BN_bin2bn(serial, sizeof serial, nullptr));
  if (!bn || !BN_to_ASN1_INTEGER(bn.get(), X509_get_serialNumber(cert.get()))) fail("self-signed certificate: serial");
  X509_gmtime_adj(X509_getm_notBefore(cert.get()), -3600);
  X509_gmtime_adj(X509_getm_notAfter(cert.get()), 825L * 24 * 3600);
  if (!X509_set_pubkey(cert.get(), key.get())) fail("self-signed certificate: public key");
  X509_NAME* name = X509_get_subject_name(cert.get());
  const std::string cn = "capstack-server " + hostName();
  X509_NAME_add_entry_by_txt(name, "O", MBSTRING_UTF8, reinterpret_cast<const unsigned char*>("capstack"), -1, -1, 0);
  X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_UTF8, reinterpret_cast<const unsigned char*>(cn.c_str()), -1, -1, 0);
  X509_set_issuer_name(cert.get(), name);

  std::string san = "DNS:localhost,IP:127.0.0.1,IP:::1";
  if (const std::string h = hostName(); !h.empty() && h.find_first_of(",: ") == std::string::npos) san += ",DNS:" + h;
  for (const auto& h : hosts) {
    if (h.empty() || h == "localhost" || h == "127.0.0.1" || h == "::1" || h == "0.0.0.0" || h == "::" ||
        h.find_first_of(", ") != std::string::npos)
      continue;
    in6_addr v6;
    in_addr v4;
    const bool ip = inet_pton(AF_INET, h.c_str(), &v4) == 1 || inet_pton(AF_INET6, h.c_str(), &v6) == 1;
    san += (ip ? ",IP:" : ",DNS:") + h;
  }
  X509V3_CTX ctx;
  X509V3_set_ctx(&ctx, cert.get(), cert.get(), nullptr, nullptr, 0);
  addExtension(cert.get(), &ctx, NID_basic_constraints, "critical,CA:FALSE");
  addExtension(cert.get(), &ctx, NID_key_usage, "critical,digitalSignature");
  addExtension(cert.get(), &ctx, NID_ext_key_usage, "serverAuth");
  addExtension(cert.get(), &ctx, NID_subject_key_identifier, "hash");
  addExtension(cert.get(), &ctx, NID_authority_key_identifier, "keyid:always");
  addExtension(cert.get(), &ctx, NID_subject_alt_name, san);
  if (!X509_sign(cert.get(), key.get(), EVP_sha256())) fail("self-signed certificate: signing");

  // The key first, readable by the owner only; then the certificate next to it.
  std::error_code ec;
  fs::remove(key_file, ec);
  const int fd = ::open(key_file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) throw std::runtime_error("cannot create '" + key_file.string() + "': " + std::system_category().message(errno));
  File kf(fdopen(fd, "wb"));
  if (!kf) {
    ::close(fd);
    throw std::runtime_error("cannot write '" + key_file.string() + "'");
  }
  if (!PEM_write_PrivateKey(kf.get(), key.get(), nullptr, nullptr, 0, nullptr, nullptr) || std::fflush(kf.get()) != 0)
    fail("cannot write '" + key_file.string() + "'");
  kf.reset();
  const fs::path tmp = cert_file.string() + ".tmp";
  File cf(std::fopen(tmp.c_str(), "wb"));
  if (!cf) throw std::runtime_error("cannot write '" + tmp.string() + "': " + std::system_category().message(errno));
  if (!PEM_write_X509(cf.get(), cert.get()) || std::fflush(cf.get()) != 0) fail("cannot write '" + tmp.string() + "'");
  cf.reset();
  fs::rename(tmp, cert_file);
}

}  // namespace

std::shared_ptr<ssl::context> makeTlsContext(const std::string& cert_file, const std::string& key_file) {
  requireReadable("--tls-cert", cert_file);
  requireReadable("--tls-key", key_file);
  auto ctx = std::make_shared<ssl::context>(ssl::context::tls_server);
  ctx->set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 | ssl::context::no_sslv3 |
                   ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1 | ssl::context::single_dh_use);
  SSL_CTX* native = ctx->native_handle();
  ERR_clear_error();
  if (SSL_CTX_use_certificate_chain_file(native, cert_file.c_str()) != 1)
    fail("--tls-cert '" + cert_file + "': not a PEM certificate (chain)");
  Key key;
  if (File f(std::fopen(key_file.c_str(), "rb")); f) key.reset(PEM_read_PrivateKey(f.get(), nullptr, nullptr, nullptr));
  if (!key) fail("--tls-key '" + key_file + "': not a PEM private key (or encrypted)");
  // OpenSSL checks the key against the certificate as it installs it.
  if (SSL_CTX_use_PrivateKey(native, key.get()) != 1 || SSL_CTX_check_private_key(native) != 1)
    fail("--tls-key '" + key_file + "' does not match the certificate '" + cert_file + "'");
  return ctx;
}

SelfSignedCertificate ensureSelfSignedCertificate(const std::string& state_dir, const std::vector<std::string>& hosts) {
  const fs::path dir = fs::path(state_dir) / "tls";
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error("--state-dir: cannot create '" + dir.string() + "': " + ec.message());
  fs::permissions(dir, fs::perms::owner_all, fs::perm_options::replace, ec);
  SelfSignedCertificate out{(dir / "cert.pem").string(), (dir / "key.pem").string(), false};
  if (Cert existing = readCertificate(out.cert_file); existing && fs::exists(out.key_file)) {
    // Reused while it is valid for another day.
    const time_t tomorrow = time(nullptr) + 24 * 3600;
    if (X509_cmp_time(X509_get0_notAfter(existing.get()), const_cast<time_t*>(&tomorrow)) > 0) return out;
  }
  writeCertificate(out.cert_file, out.key_file, hosts);
  out.created = true;
  return out;
}

std::string certificateFingerprint(const std::string& cert_file) {
  const Cert cert = readCertificate(cert_file);
  if (!cert) throw std::runtime_error("--tls-cert '" + cert_file + "': not a PEM certificate");
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (!X509_digest(cert.get(), EVP_sha256(), md, &n)) fail("certificate fingerprint");
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out;
  for (unsigned int i = 0; i < n; ++i) {
    if (i) out += ':';
    out += kHex[md[i] >> 4];
    out += kHex[md[i] & 15];
  }
  return out;
}

std::vector<std::string> lanAddresses() {
  std::vector<std::string> out;
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return out;
  for (const ifaddrs* a = list; a; a = a->ifa_next) {
    if (!a->ifa_addr || a->ifa_addr->sa_family != AF_INET) continue;
    const auto* in = reinterpret_cast<const sockaddr_in*>(a->ifa_addr);
    if ((ntohl(in->sin_addr.s_addr) >> 24) == 127) continue;
    char text[INET_ADDRSTRLEN];
    if (inet_ntop(AF_INET, &in->sin_addr, text, sizeof text)) out.emplace_back(text);
  }
  freeifaddrs(list);
  return out;
}

std::string defaultStateDir() {
  if (const char* x = std::getenv("XDG_STATE_HOME"); x && *x) return (fs::path(x) / "capstack").string();
  if (const char* h = std::getenv("HOME"); h && *h) return (fs::path(h) / ".local/state/capstack").string();
  return ".capstack";
}

}  // namespace capstack::server
