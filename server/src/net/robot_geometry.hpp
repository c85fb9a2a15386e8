#pragma once
// The robot's drawable geometry for viewers (docs/protocol.md, "GET /api/model" and "Meshes"): per
// link its joint (so that a viewer can compute any configuration's link poses), its visual elements
// and its mesh collision elements, and the mesh files they reference, served read-only at
// /api/meshes/<id>. Only those files, looked up by id: a client never names a path.

#include "capstack/model/robot_model.hpp"

#include <nlohmann/json.hpp>

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace capstack::server {

class RobotGeometry {
 public:
  struct MeshFile {
    std::string path;    // canonical, a regular file
    std::string format;  // "stl", "dae" or "obj"
  };

  // Resolves and checks every mesh file of the model once (the model never changes after load).
  explicit RobotGeometry(const model::RobotModel& model);

  // What the model document adds to links[link]: "kinematics", "visuals", "collision_meshes".
  const nlohmann::json& linkFields(std::size_t link) const { return links_.at(link); }
  // The file of id ("0", "1"...: decimal, no sign, no leading zeros), or nullptr.
  const MeshFile* find(std::string_view id) const;
  std::size_t meshCount() const { return files_.size(); }

 private:
  nlohmann::json element(const model::CollisionGeometry& g);
  std::vector<MeshFile> files_;
  std::vector<nlohmann::json> links_;
};

// Content-Type of a mesh format: model/stl, model/vnd.collada+xml, model/obj.
std::string_view meshContentType(std::string_view format);

}  // namespace capstack::server
