#pragma once
// The robot's capsule decomposition: capsules fixed on links, and where they come from.

#include "capstack/fitting/mesh_capsule_fit.hpp"
#include "capstack/model/robot_model.hpp"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace capstack::collision {

// A capsule fixed on a link: the segment a_L–b_L (link frame) swept by a sphere of `radius`.
struct LinkCapsule {
  std::string name;
  int link = -1;
  Eigen::Vector3d a_L = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_L = Eigen::Vector3d::Zero();
  double radius = 0.0;  // [m], > 0
};

// Capsule file (docs/configuration.md, "capstack.capsules/1"): JSON with a "capsules" array of
// {name, link, a:[x,y,z], b:[x,y,z], radius}. Throws model::ModelError naming the file and entry on
// malformed JSON, unknown links, duplicate names, non-finite points or a non-positive radius.
std::vector<LinkCapsule> loadCapsuleFile(const std::string& path, const model::RobotModel& model);
std::vector<LinkCapsule> parseCapsules(const std::string& json_text, const model::RobotModel& model,
                                       const std::string& source = "<string>");

// Capsules derived from the URDF's collision elements, per link:
//  - <capsule> elements as they are;
//  - a <cylinder> with a <sphere> of the same radius on each end cap (the convention some URDFs use
//    for capsules, e.g. the Panda) becomes one capsule, the three elements consumed;
//  - remaining boxes, cylinders and spheres get a fitted capsule that covers them;
//  - meshes (STL, COLLADA, OBJ) get up to fit.max_capsules covering capsules (fitting/), cached in
//    cache_dir (fitting/capsule_cache.hpp; "" = no cache).
// Names are "<link>" or "<link>_<k>" for k > 0. Throws model::ModelError naming the URDF, the link
// and the mesh URI when a collision mesh cannot be resolved or read.
struct MeshFitReport {
  std::string link, mesh_uri, mesh_path;
  int capsules = 0;
  double capsule_volume = 0.0;  // Σ of this element's capsules [m³]
  double hull_volume = 0.0;     // the mesh's convex hull [m³]
  bool from_cache = false;
};
struct DerivedCapsules {
  std::vector<LinkCapsule> capsules;
  std::vector<MeshFitReport> meshes;  // one per mesh collision element
  std::vector<std::string> notes;
};
struct DeriveOptions {
  fitting::FitOptions fit;
  std::string cache_dir;  // capsulesFromCollisionGeometry(model) uses fitting::defaultCacheDir()
};
DerivedCapsules capsulesFromCollisionGeometry(const model::RobotModel& model);
DerivedCapsules capsulesFromCollisionGeometry(const model::RobotModel& model, const DeriveOptions& options);

// A capsule file (capstack.capsules/1) holding `capsules`, for review and for robot.capsules.
std::string capsuleFileJson(const std::vector<LinkCapsule>& capsules, const model::RobotModel& model);

}  // namespace capstack::collision
