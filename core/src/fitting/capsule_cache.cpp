#include "capstack/fitting/capsule_cache.hpp"

#include "capstack/geometry/capsule_fit.hpp"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>

#include <unistd.h>

namespace capstack::fitting {
namespace {

namespace fs = std::filesystem;
constexpr const char* kFitterVersion = "capstack-mesh-fit/1";

std::string key(std::uint64_t content, const Eigen::Vector3d& scale, const FitOptions& o) {
  char text[256];
  std::snprintf(text, sizeof text, "%s %016llx %.17g %.17g %.17g %d %.17g %.17g", kFitterVersion,
                static_cast<unsigned long long>(content), scale.x(), scale.y(), scale.z(), o.max_capsules, o.split_ratio, o.min_gain);
  std::uint64_t h = 1469598103934665603ULL;
  for (const char* c = text; *c != '\0'; ++c) {
    h ^= static_cast<unsigned char>(*c);
    h *= 1099511628211ULL;
  }
  char hex[40];
  std::snprintf(hex, sizeof hex, "%016llx-%016llx", static_cast<unsigned long long>(content), static_cast<unsigned long long>(h));
  return hex;
}

nlohmann::json vec(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

std::optional<MeshFit> read(const fs::path& file) {
  std::ifstream in(file);
  if (!in) return std::nullopt;
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    if (j.value("format", "") != kFitterVersion) return std::nullopt;
    MeshFit f;
    f.hull_volume = j.at("hull_volume").get<double>();
    for (const nlohmann::json& c : j.at("capsules")) {
      geometry::CapsuleSegment s;
      for (int i = 0; i < 3; ++i) {
        s.p0[i] = c.at("a").at(static_cast<std::size_t>(i)).get<double>();
        s.p1[i] = c.at("b").at(static_cast<std::size_t>(i)).get<double>();
      }
      s.radius = c.at("radius").get<double>();
      if (!s.p0.allFinite() || !s.p1.allFinite() || !(s.radius > 0.0)) return std::nullopt;
      f.capsules.push_back(s);
      f.capsule_volume += geometry::capsule_volume(s.radius, (s.p1 - s.p0).norm());
    }
    if (f.capsules.empty()) return std::nullopt;
    return f;
  } catch (const nlohmann::json::exception&) {
    return std::nullopt;  // a damaged cache file is refitted and overwritten
  }
}

void write(const fs::path& file, const std::string& mesh, const MeshFit& f) {
  std::error_code ec;
  fs::create_directories(file.parent_path(), ec);
  if (ec) return;
  nlohmann::json j = {{"format", kFitterVersion}, {"mesh", mesh}, {"hull_volume", f.hull_volume}, {"capsules", nlohmann::json::array()}};
  for (const geometry::CapsuleSegment& s : f.capsules) j["capsules"].push_back({{"a", vec(s.p0)}, {"b", vec(s.p1)}, {"radius", s.radius}});
  const fs::path tmp = file.string() + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp);
    if (!out) return;
    out << j.dump(1) << '\n';
    if (!out) return;
  }
  fs::rename(tmp, file, ec);  // atomic: concurrent loaders never see half a file
  if (ec) fs::remove(tmp, ec);
}

}  // namespace

std::string defaultCacheDir() {
  if (const char* d = std::getenv("CAPSTACK_CACHE_DIR")) return d;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x != nullptr && *x != '\0') return (fs::path(x) / "capstack").string();
  if (const char* h = std::getenv("HOME"); h != nullptr && *h != '\0') return (fs::path(h) / ".cache" / "capstack").string();
  return "";
}

CachedFit fitMeshFile(const std::string& path, const Eigen::Vector3d& scale, const FitOptions& options,
                      const std::string& cache_dir) {
  CachedFit out;
  fs::path file;
  if (!cache_dir.empty()) {
    file = fs::path(cache_dir) / "mesh-capsules" / (key(mesh::fileContentHash(path), scale, options) + ".json");
    if (std::optional<MeshFit> f = read(file)) {
      out.fit = std::move(*f);
      out.from_cache = true;
      return out;
    }
  }
  out.fit = fitMesh(mesh::loadMesh(path, scale), options);
  if (!cache_dir.empty()) write(file, path, out.fit);
  return out;
}

}  // namespace capstack::fitting
