#include "net/robot_geometry.hpp"

#include "capstack/scenario/json_values.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <system_error>

namespace capstack::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using model::CollisionGeometry;

json pose(const Eigen::Isometry3d& X) {
  const Eigen::Quaterniond q(X.linear());
  return json::array({X.translation().x(), X.translation().y(), X.translation().z(), q.x(), q.y(), q.z(), q.w()});
}

std::string formatOf(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".stl" || ext == ".dae" || ext == ".obj") return ext.substr(1);
  return "";
}

const char* jointType(model::JointType t) {
  switch (t) {
    case model::JointType::Revolute: return "revolute";
    case model::JointType::Continuous: return "continuous";
    case model::JointType::Prismatic: return "prismatic";
    case model::JointType::Fixed: break;
  }
  return "fixed";
}

}  // namespace

RobotGeometry::RobotGeometry(const model::RobotModel& model) {
  for (const auto& link : model.links) {
    json fields;
    if (link.parent_joint >= 0) {
      const auto& j = model.joints[static_cast<std::size_t>(link.parent_joint)];
      fields["kinematics"] = {{"type", jointType(j.type)},
                              {"origin", pose(j.X_PJ)},
                              {"axis", scenario::toJson(j.axis)},
                              {"q", j.q_index >= 0 ? json(j.q_index) : json(nullptr)},
                              {"multiplier", j.multiplier},
                              {"offset", j.offset}};
    } else {
      fields["kinematics"] = nullptr;
    }
    json visuals = json::array();
    for (const auto& v : link.visuals) {
      json e = element(v.geometry);
      e["material"] = v.material.empty() ? json(nullptr) : json(v.material);
      e["color"] = v.has_color ? json::array({v.rgba[0], v.rgba[1], v.rgba[2], v.rgba[3]}) : json(nullptr);
      visuals.push_back(std::move(e));
    }
    json collision_meshes = json::array();
    for (const auto& c : link.collisions)
      if (c.kind == CollisionGeometry::Kind::Mesh) collision_meshes.push_back(element(c));
    fields["visuals"] = std::move(visuals);
    fields["collision_meshes"] = std::move(collision_meshes);
    links_.push_back(std::move(fields));
  }
}

json RobotGeometry::element(const CollisionGeometry& g) {
  json e{{"origin", pose(g.X_LG)}};
  switch (g.kind) {
    case CollisionGeometry::Kind::Sphere: e["type"] = "sphere", e["radius"] = g.radius; return e;
    case CollisionGeometry::Kind::Box: e["type"] = "box", e["size"] = scenario::toJson(g.box_size); return e;
    case CollisionGeometry::Kind::Cylinder: e["type"] = "cylinder", e["radius"] = g.radius, e["length"] = g.length; return e;
    case CollisionGeometry::Kind::Capsule: e["type"] = "capsule", e["radius"] = g.radius, e["length"] = g.length; return e;
    case CollisionGeometry::Kind::Mesh: break;
  }
  e["type"] = "mesh";
  e["uri"] = g.mesh_uri;
  e["scale"] = scenario::toJson(g.mesh_scale);
  e["url"] = nullptr;
  e["format"] = nullptr;
  std::error_code ec;
  const fs::path real = g.mesh_path.empty() ? fs::path() : fs::canonical(g.mesh_path, ec);
  if (g.mesh_path.empty()) {
    e["error"] = "unknown package (map it in robot.packages or put it on ROS_PACKAGE_PATH)";
  } else if (ec || !fs::is_regular_file(real, ec)) {
    e["error"] = "mesh file not found";
  } else if (const std::string format = formatOf(real.string()); format.empty()) {
    e["error"] = "unsupported mesh format (STL, COLLADA and OBJ are served)";
  } else {
    auto it = std::find_if(files_.begin(), files_.end(), [&](const MeshFile& f) { return f.path == real.string(); });
    if (it == files_.end()) it = files_.insert(files_.end(), MeshFile{real.string(), format});
    e["url"] = "api/meshes/" + std::to_string(it - files_.begin());
    e["format"] = format;
  }
  return e;
}

const RobotGeometry::MeshFile* RobotGeometry::find(std::string_view id) const {
  if (id.empty() || id.size() > 9 || (id.size() > 1 && id.front() == '0')) return nullptr;
  std::size_t n = 0;
  for (const char c : id) {
    if (c < '0' || c > '9') return nullptr;
    n = n * 10 + static_cast<std::size_t>(c - '0');
  }
  return n < files_.size() ? &files_[n] : nullptr;
}

std::string_view meshContentType(std::string_view format) {
  if (format == "stl") return "model/stl";
  if (format == "dae") return "model/vnd.collada+xml";
  if (format == "obj") return "model/obj";
  return "application/octet-stream";
}

}  // namespace capstack::server
