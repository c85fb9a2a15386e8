#pragma once
// HTTPS and WSS: the server's TLS context from a certificate and key (PEM), and a self-signed
// certificate made once under a state directory for a LAN where no CA-signed one exists
// (docs/server.md, "HTTPS"; docs/xr.md).

#include <boost/asio/ssl/context.hpp>

#include <memory>
#include <string>
#include <vector>

namespace capstack::server {

// Throws std::runtime_error naming the file and what is wrong with it (missing, not PEM, the key
// not matching the certificate).
std::shared_ptr<boost::asio::ssl::context> makeTlsContext(const std::string& cert_file, const std::string& key_file);

struct SelfSignedCertificate {
  std::string cert_file, key_file;
  bool created = false;  // false: an existing, still valid one was reused
};

// <state_dir>/tls/{cert,key}.pem: made when missing or expired (an EC P-256 key, valid 825 days,
// subject alternative names localhost, 127.0.0.1, ::1, the host name and `hosts`), else reused.
// The key file is created with mode 0600. Throws std::runtime_error.
SelfSignedCertificate ensureSelfSignedCertificate(const std::string& state_dir, const std::vector<std::string>& hosts);

// "AB:CD:..." (SHA-256 of the DER certificate), as browsers show it.
std::string certificateFingerprint(const std::string& cert_file);

// This machine's IPv4 addresses other than loopback (for the URL a headset on the LAN opens).
std::vector<std::string> lanAddresses();

// The default state directory: $XDG_STATE_HOME/capstack, else ~/.local/state/capstack, else ./.capstack.
std::string defaultStateDir();

}  // namespace capstack::server
