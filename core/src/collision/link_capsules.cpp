#include "capstack/collision/link_capsules.hpp"

#include "capstack/fitting/capsule_cache.hpp"
#include "capstack/geometry/capsule_fit.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

namespace capstack::collision {
namespace {

using model::CollisionGeometry;
using model::ModelError;

Eigen::Vector3d point(const nlohmann::json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) throw ModelError(where + " must be an array [x, y, z]");
  Eigen::Vector3d p;
  for (int i = 0; i < 3; ++i) {
    if (!j[static_cast<std::size_t>(i)].is_number()) throw ModelError(where + " must hold numbers");
    p[i] = j[static_cast<std::size_t>(i)].get<double>();
  }
  if (!p.allFinite()) throw ModelError(where + " is not finite");
  return p;
}

std::string linkedName(const std::string& link, int k) { return k == 0 ? link : link + "_" + std::to_string(k); }

}  // namespace

std::vector<LinkCapsule> parseCapsules(const std::string& json_text, const model::RobotModel& model,
                                       const std::string& source) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(json_text);
  } catch (const nlohmann::json::parse_error& e) {
    throw ModelError(source + ": malformed JSON: " + e.what());
  }
  if (!doc.is_object() || !doc.contains("capsules") || !doc["capsules"].is_array())
    throw ModelError(source + ": expected an object with a \"capsules\" array");
  std::vector<LinkCapsule> out;
  std::set<std::string> names;
  std::size_t index = 0;
  for (const nlohmann::json& c : doc["capsules"]) {
    const std::string where = source + ": capsule #" + std::to_string(index++);
    if (!c.is_object() || !c.contains("name") || !c["name"].is_string() || !c.contains("link") || !c["link"].is_string())
      throw ModelError(where + " needs string fields \"name\" and \"link\"");
    LinkCapsule cap;
    cap.name = c["name"].get<std::string>();
    const std::string named = source + ": capsule '" + cap.name + "'";
    if (!names.insert(cap.name).second) throw ModelError(named + " is defined twice");
    cap.link = model.linkIndex(c["link"].get<std::string>());
    if (cap.link < 0) throw ModelError(named + ": unknown link '" + c["link"].get<std::string>() + "'");
    if (!c.contains("a") || !c.contains("b")) throw ModelError(named + " needs end points \"a\" and \"b\"");
    cap.a_L = point(c["a"], named + ": \"a\"");
    cap.b_L = point(c["b"], named + ": \"b\"");
    if (!c.contains("radius") || !c["radius"].is_number() || !std::isfinite(c["radius"].get<double>()) ||
        c["radius"].get<double>() <= 0.0)
      throw ModelError(named + ": \"radius\" must be a number > 0");
    cap.radius = c["radius"].get<double>();
    out.push_back(cap);
  }
  return out;
}

std::vector<LinkCapsule> loadCapsuleFile(const std::string& path, const model::RobotModel& model) {
  std::ifstream in(path);
  if (!in) throw ModelError(path + ": cannot open file");
  std::stringstream text;
  text << in.rdbuf();
  return parseCapsules(text.str(), model, path);
}

DerivedCapsules capsulesFromCollisionGeometry(const model::RobotModel& model) {
  DeriveOptions options;
  options.cache_dir = fitting::defaultCacheDir();
  return capsulesFromCollisionGeometry(model, options);
}

std::string capsuleFileJson(const std::vector<LinkCapsule>& capsules, const model::RobotModel& model) {
  auto vec = [](const Eigen::Vector3d& v) {
    auto round = [](double x) { return std::round(x * 1e9) / 1e9; };  // nm: readable, still covering after the radius margin
    return nlohmann::json::array({round(v.x()), round(v.y()), round(v.z())});
  };
  std::string out = "{ \"format\": \"capstack.capsules/1\", \"capsules\": [\n";
  for (std::size_t i = 0; i < capsules.size(); ++i) {
    const LinkCapsule& c = capsules[i];
    const nlohmann::json j = {{"name", c.name}, {"link", model.links[static_cast<std::size_t>(c.link)].name},
                              {"a", vec(c.a_L)}, {"b", vec(c.b_L)}, {"radius", std::ceil((c.radius + 2e-9) * 1e9) / 1e9}};
    out += "  " + j.dump() + (i + 1 < capsules.size() ? ",\n" : "\n");
  }
  return out + "] }\n";
}

DerivedCapsules capsulesFromCollisionGeometry(const model::RobotModel& model, const DeriveOptions& options) {
  DerivedCapsules out;
  for (std::size_t li = 0; li < model.links.size(); ++li) {
    const model::Link& link = model.links[li];
    std::vector<bool> used(link.collisions.size(), false);
    int k = 0;
    auto add = [&](const geometry::CapsuleSegment& c) {
      out.capsules.push_back({linkedName(link.name, k++), static_cast<int>(li), c.p0, c.p1, c.radius});
    };
    // Cylinder + two end spheres of the same radius = one capsule.
    for (std::size_t ci = 0; ci < link.collisions.size(); ++ci) {
      const CollisionGeometry& cyl = link.collisions[ci];
      if (cyl.kind != CollisionGeometry::Kind::Cylinder) continue;
      const Eigen::Vector3d ends[2] = {cyl.X_LG * Eigen::Vector3d(0, 0, 0.5 * cyl.length),
                                       cyl.X_LG * Eigen::Vector3d(0, 0, -0.5 * cyl.length)};
      // Real files write rpy="1.57 0 0" for π/2, which moves the end caps by ~1e-3 of the length.
      const double tol = 1e-6 + 0.02 * cyl.radius;
      int caps[2] = {-1, -1};
      for (int e = 0; e < 2; ++e)
        for (std::size_t si = 0; si < link.collisions.size(); ++si) {
          const CollisionGeometry& s = link.collisions[si];
          if (used[si] || si == ci || s.kind != CollisionGeometry::Kind::Sphere || static_cast<int>(si) == caps[0]) continue;
          if (std::abs(s.radius - cyl.radius) <= tol && (s.X_LG.translation() - ends[e]).norm() <= tol) {
            caps[e] = static_cast<int>(si);
            break;
          }
        }
      if (caps[0] < 0 || caps[1] < 0) continue;
      used[ci] = used[static_cast<std::size_t>(caps[0])] = used[static_cast<std::size_t>(caps[1])] = true;
      add(geometry::CapsuleSegment{ends[1], ends[0], cyl.radius});
    }
    for (std::size_t ci = 0; ci < link.collisions.size(); ++ci) {
      if (used[ci]) continue;
      const CollisionGeometry& g = link.collisions[ci];
      switch (g.kind) {
        case CollisionGeometry::Kind::Capsule:
          add(geometry::fit_capsule(geometry::Capsule{g.radius, g.length}, g.X_LG));
          break;
        case CollisionGeometry::Kind::Cylinder: add(geometry::fit_capsule(geometry::Cylinder{g.radius, g.length}, g.X_LG)); break;
        case CollisionGeometry::Kind::Sphere: add(geometry::fit_capsule(geometry::Sphere{g.radius}, g.X_LG)); break;
        case CollisionGeometry::Kind::Box: add(geometry::fit_capsule(geometry::Box{g.box_size}, g.X_LG)); break;
        case CollisionGeometry::Kind::Mesh: {
          const std::string where = model.source + ": link '" + link.name + "': collision mesh '" + g.mesh_uri + "'";
          if (g.mesh_path.empty())
            throw ModelError(where + ": unknown package (map it in robot.packages or put it on ROS_PACKAGE_PATH)");
          fitting::CachedFit fit;
          try {
            fit = fitting::fitMeshFile(g.mesh_path, g.mesh_scale, options.fit, options.cache_dir);
          } catch (const ModelError& e) {
            throw ModelError(where + ": " + e.what());
          }
          for (const geometry::CapsuleSegment& c : fit.fit.capsules) add({g.X_LG * c.p0, g.X_LG * c.p1, c.radius});
          out.meshes.push_back({link.name, g.mesh_uri, g.mesh_path, static_cast<int>(fit.fit.capsules.size()),
                                fit.fit.capsule_volume, fit.fit.hull_volume, fit.from_cache});
          char ratio[32];
          std::snprintf(ratio, sizeof ratio, "%.2f", fit.fit.capsule_volume / std::max(fit.fit.hull_volume, 1e-300));
          out.notes.push_back("link '" + link.name + "': " + std::to_string(fit.fit.capsules.size()) + " capsule(s) fitted to mesh '" +
                              g.mesh_uri + "' (capsule/hull volume " + ratio + (fit.from_cache ? ", from the cache)" : ")"));
          break;
        }
      }
    }
  }
  return out;
}

}  // namespace capstack::collision
