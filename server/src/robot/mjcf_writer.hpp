#pragma once
// Writes a MuJoCo MJCF document from capstack's model: one body per URDF link (the root link is
// the world body), its joint with limits, damping, friction and armature, its inertial, the
// collision capsules as capsule geoms, one mocap body per object slot, one position servo per
// independent joint, mimic joints as joint equalities, and one explicit contact pair per
// collision-matrix pair (docs/configuration.md, "Robot backends").

#include "capstack/collision/collision_matrix.hpp"
#include "capstack/model/robot_model.hpp"
#include "capstack/model/urdf_dynamics.hpp"

#include <Eigen/Core>

#include <string>

namespace capstack::server {

struct MjcfOptions {
  double timestep = 0.0005;  // [s]
  Eigen::Vector3d gravity{0.0, 0.0, -9.81};
  // Per independent joint (size nq): servo stiffness [N m/rad], damping [N m s/rad], torque limit
  // [N m] (+inf: unlimited), reflected rotor inertia [kg m²].
  Eigen::VectorXd kp, kv, effort, armature;
  // Contacts between the protected geoms are detected (not acted on) this far beyond each pair's
  // d_s, so that their distance is observable before they touch.
  double detection_margin = 0.02;  // [m]
};

// Names in the document: bodies and joints as in the URDF; geoms "capsule:<capsule name>"; mocap
// bodies and their geoms "object:<slot>"; actuators "servo:<joint>".
std::string capsuleGeomName(const std::string& capsule);
std::string objectName(int slot);
std::string servoName(const std::string& joint);

// Throws std::invalid_argument when an option vector has the wrong size or a gain is not > 0.
std::string writeMjcf(const model::RobotModel& model, const model::RobotDynamics& dynamics,
                      const collision::CollisionMatrix& collisions, const MjcfOptions& options);

}  // namespace capstack::server
