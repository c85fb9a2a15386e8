#pragma once
// The URDF's dynamic properties — link inertias, joint effort limits, damping and friction — which
// the kinematic controller does not use and a physics backend does. Indexed like the RobotModel
// they were loaded for.

#include "capstack/model/robot_model.hpp"

#include <Eigen/Geometry>

#include <limits>
#include <string>
#include <vector>

namespace capstack::model {

struct LinkInertial {
  bool present = false;  // false: the URDF gives no <inertial>
  double mass = 0.0;     // [kg]
  Eigen::Isometry3d X_LI = Eigen::Isometry3d::Identity();  // inertial frame (centre of mass) in the link frame
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();        // about the centre of mass, in the inertial frame [kg m²]
};

struct JointDynamics {
  double effort = std::numeric_limits<double>::infinity();  // [N m] or [N]; +inf when the URDF gives none
  double damping = 0.0;                                     // [N m s/rad] or [N s/m]
  double friction = 0.0;                                    // [N m] or [N] (static friction)
};

struct RobotDynamics {
  std::vector<LinkInertial> links;   // per RobotModel::links
  std::vector<JointDynamics> joints;  // per RobotModel::joints
};

// Reads the URDF at model.source again (it must be the file `model` was loaded from). Throws
// ModelError naming the file, link or joint on a missing file, a negative mass or inertia, or a
// negative effort, damping or friction.
RobotDynamics loadUrdfDynamics(const RobotModel& model);
RobotDynamics parseUrdfDynamics(const std::string& xml, const RobotModel& model, const std::string& source);

}  // namespace capstack::model
