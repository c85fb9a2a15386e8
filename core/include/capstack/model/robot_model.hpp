#pragma once
// The constant robot model: links, joints, limits and collision geometry, loaded from URDF.
// Per-tick state lives elsewhere (kinematics::KinematicsData); this type never changes after load.

#include <Eigen/Geometry>

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace capstack::model {

enum class JointType { Fixed, Revolute, Continuous, Prismatic };

// Collision geometry of a link as written in the URDF (after resolving mesh paths).
struct CollisionGeometry {
  enum class Kind { Sphere, Box, Cylinder, Capsule, Mesh };
  Kind kind = Kind::Sphere;
  std::string name;             // the <collision name=".."> attribute, may be empty
  Eigen::Isometry3d X_LG = Eigen::Isometry3d::Identity();  // geometry frame in the link frame
  double radius = 0.0;          // sphere, cylinder, capsule [m]
  double length = 0.0;          // cylinder, capsule: along the geometry's z axis [m]
  Eigen::Vector3d box_size = Eigen::Vector3d::Zero();    // full edge lengths [m]
  std::string mesh_uri;         // as written
  std::string mesh_path;        // resolved file path ("" when it could not be resolved)
  Eigen::Vector3d mesh_scale = Eigen::Vector3d::Ones();  // <mesh scale="x y z">
};

// Visual geometry of a link (<visual>): the same shapes as collision geometry (a mesh whose file
// cannot be found keeps mesh_path "": visuals never stop a load), and the material's colour.
struct VisualGeometry {
  CollisionGeometry geometry;
  std::string material;  // the material's name, may be empty
  bool has_color = false;
  Eigen::Vector4d rgba = Eigen::Vector4d(0.7, 0.7, 0.7, 1.0);  // <color rgba>, when has_color
};

struct Link {
  std::string name;
  int parent_joint = -1;  // index into RobotModel::joints, -1 for the root
  std::vector<CollisionGeometry> collisions;
  std::vector<VisualGeometry> visuals;
};

struct Joint {
  std::string name;
  JointType type = JointType::Fixed;
  int parent_link = -1;
  int child_link = -1;
  Eigen::Isometry3d X_PJ = Eigen::Isometry3d::Identity();  // joint frame in the parent link at q = 0
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();          // unit, in the joint frame
  // Where this joint's value comes from: value = multiplier * q[q_index] + offset.
  // A plain actuated joint has multiplier 1 and offset 0; a mimic joint points at its master.
  int q_index = -1;  // -1 for fixed joints
  double multiplier = 1.0;
  double offset = 0.0;
  bool is_mimic = false;
};

// Thrown by the loaders with a message naming the file, link or joint at fault.
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Default joint acceleration limits: a typical arm joint brakes from 2.5 rad/s in 0.125 s.
inline constexpr double kDefaultAcceleration = 20.0;       // [rad/s²]
inline constexpr double kDefaultLinearAcceleration = 5.0;  // [m/s²]

struct RobotModel {
  std::string name;
  std::string source;  // file path or "<string>", used in messages
  // Links in topological order: parents before children; links[0] is the root (world frame).
  std::vector<Link> links;
  // Joints in topological order; joints[i] moves links[joints[i].child_link].
  std::vector<Joint> joints;

  // The independent joint coordinates q (actuated, non-mimic joints), in topological order.
  int nq = 0;
  std::vector<std::string> q_names;
  std::vector<int> q_joint;        // q index -> joint index
  Eigen::VectorXd q_lower, q_upper;  // [rad] or [m]; ±infinity for continuous joints
  Eigen::VectorXd v_max;             // [rad/s] or [m/s]; +infinity when the URDF gives none
  // [rad/s²] or [m/s²]. URDF has no acceleration limits: the loader sets kDefaultAcceleration
  // (revolute/continuous) or kDefaultLinearAcceleration (prismatic); a scenario may override them.
  Eigen::VectorXd a_max;

  // For every link, the joints between it and the root that move it (q_index >= 0), root first.
  std::vector<std::vector<int>> support;

  int linkIndex(const std::string& link_name) const;    // -1 when absent
  int jointIndex(const std::string& joint_name) const;  // -1 when absent
  int qIndex(const std::string& joint_name) const;      // -1 when absent or not independent
  // Throws ModelError naming the link when absent.
  int requireLink(const std::string& link_name) const;
  Eigen::VectorXd neutralConfiguration() const;  // 0 clamped into the limits
};

// package name -> directory, for package:// mesh URIs.
using PackageMap = std::map<std::string, std::string>;

// Directories searched for a package the PackageMap does not name, in order: each entry of
// ROS_PACKAGE_PATH (the package is the entry itself when its folder is named like the package, or
// the sub-folder <entry>/<name>), then <prefix>/share/<name> for each entry of AMENT_PREFIX_PATH.
struct PackageSearchPath {
  std::vector<std::string> package_dirs;  // ROS_PACKAGE_PATH-style
  std::vector<std::string> prefixes;      // AMENT_PREFIX_PATH-style
  static PackageSearchPath fromEnvironment();
  std::string find(const std::string& package) const;  // "" when absent
};

// Parse a URDF. Throws ModelError with file/link/joint context on malformed XML, missing links,
// several roots, cycles, zero axes, bad limits or mimic references. <capsule> collision elements,
// which urdfdom drops silently, are read by our own pass and kept as CollisionGeometry::Capsule.
RobotModel loadUrdfFile(const std::string& path, const PackageMap& packages = {});
RobotModel loadUrdfString(const std::string& xml, const PackageMap& packages = {},
                          const std::string& source = "<string>");

// Resolve package://pkg/rel (through `packages`, then the environment's PackageSearchPath),
// file:///abs and plain paths (relative to base_dir). Returns "" when the package is unknown. Does
// not check that the file exists.
std::string resolveUri(const std::string& uri, const PackageMap& packages, const std::string& base_dir);
std::string resolveUri(const std::string& uri, const PackageMap& packages, const std::string& base_dir,
                       const PackageSearchPath& search);

}  // namespace capstack::model
