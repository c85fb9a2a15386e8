#include "net/static_files.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <system_error>

namespace capstack::server {
namespace {

namespace fs = std::filesystem;

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::optional<std::string> percentDecode(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '%') {
      out.push_back(s[i]);
      continue;
    }
    if (i + 2 >= s.size()) return std::nullopt;
    const int hi = hexValue(s[i + 1]), lo = hexValue(s[i + 2]);
    if (hi < 0 || lo < 0) return std::nullopt;
    out.push_back(static_cast<char>(hi * 16 + lo));
    i += 2;
  }
  return out;
}

bool within(const fs::path& root, const fs::path& p) {
  const auto r = root.native(), s = p.native();
  return s == r || (s.size() > r.size() && s.compare(0, r.size(), r) == 0 && s[r.size()] == '/');
}

}  // namespace

std::optional<std::string> resolveStaticPath(const std::string& root, std::string_view target) {
  if (const auto q = target.find_first_of("?#"); q != std::string_view::npos) target = target.substr(0, q);
  if (target.empty() || target.front() != '/') return std::nullopt;
  const auto decoded = percentDecode(target);
  if (!decoded) return std::nullopt;
  const std::string& path = *decoded;
  if (path.find('\0') != std::string::npos || path.find('\\') != std::string::npos) return std::nullopt;
  // Reject any "." or ".." segment outright instead of normalising it.
  std::size_t start = 1;
  while (start <= path.size()) {
    const std::size_t end = std::min(path.find('/', start), path.size());
    const std::string_view seg(path.data() + start, end - start);
    if (seg == "." || seg == "..") return std::nullopt;
    start = end + 1;
  }
  std::error_code ec;
  const fs::path root_canonical = fs::canonical(root, ec);
  if (ec) return std::nullopt;
  fs::path p = root_canonical / fs::path(path.substr(1));
  if (fs::is_directory(p, ec)) p /= "index.html";
  const fs::path real = fs::canonical(p, ec);
  if (ec || !within(root_canonical, real) || !fs::is_regular_file(real, ec)) return std::nullopt;
  return real.string();
}

std::string_view mimeType(std::string_view path) {
  const auto dot = path.rfind('.');
  if (dot == std::string_view::npos) return "application/octet-stream";
  std::string ext(path.substr(dot + 1));
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == "html" || ext == "htm") return "text/html; charset=utf-8";
  if (ext == "js" || ext == "mjs") return "text/javascript; charset=utf-8";
  if (ext == "css") return "text/css; charset=utf-8";
  if (ext == "json" || ext == "map") return "application/json";
  if (ext == "wasm") return "application/wasm";
  if (ext == "svg") return "image/svg+xml";
  if (ext == "png") return "image/png";
  if (ext == "jpg" || ext == "jpeg") return "image/jpeg";
  if (ext == "gif") return "image/gif";
  if (ext == "ico") return "image/vnd.microsoft.icon";
  if (ext == "webp") return "image/webp";
  if (ext == "txt" || ext == "md") return "text/plain; charset=utf-8";
  if (ext == "woff") return "font/woff";
  if (ext == "woff2") return "font/woff2";
  if (ext == "glb") return "model/gltf-binary";
  if (ext == "gltf") return "model/gltf+json";
  if (ext == "stl") return "model/stl";
  if (ext == "urdf" || ext == "xml" || ext == "srdf") return "application/xml";
  return "application/octet-stream";
}

std::vector<std::string> missingDashboardAssets(const std::string& root) {
  static constexpr const char* kAssets[] = {
      "index.html",
      "src/main.js",
      "node_modules/three/build/three.module.js",
      "node_modules/three/examples/jsm/controls/OrbitControls.js",
      "node_modules/three/examples/jsm/controls/TransformControls.js",
  };
  std::vector<std::string> missing;
  std::error_code ec;
  for (const char* a : kAssets)
    if (!fs::is_regular_file(fs::path(root) / a, ec)) missing.emplace_back(a);
  return missing;
}

std::string dashboardPrepareCommand(const std::string& root) {
  std::error_code ec;
  const fs::path script = fs::path(root) / "prepare.sh";
  if (fs::is_regular_file(script, ec)) return "bash " + script.string();
  return "cd " + root + " && npm ci";
}

}  // namespace capstack::server
