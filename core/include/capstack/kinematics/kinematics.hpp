#pragma once
// Forward kinematics and Jacobians. (const RobotModel&, KinematicsData&, inputs) in, Data out;
// nothing here allocates once KinematicsData is constructed for its model.

#include "capstack/model/robot_model.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace capstack::kinematics {

using Matrix6X = Eigen::Matrix<double, 6, Eigen::Dynamic>;

// Per-configuration workspace sized for one model.
struct KinematicsData {
  explicit KinematicsData(const model::RobotModel& model);

  Eigen::VectorXd q;                       // the configuration FK was last run at (size nq)
  std::vector<Eigen::Isometry3d> X_WL;     // pose of every link in the world (root) frame
  std::vector<Eigen::Vector3d> axis_W;     // every joint's unit axis in the world frame
  std::vector<Eigen::Vector3d> origin_W;   // every joint's origin in the world frame
};

// Poses of all links, joint axes and origins for q (size nq; mimic joints follow their master).
void forwardKinematics(const model::RobotModel& model, KinematicsData& data,
                       const Eigen::Ref<const Eigen::VectorXd>& q);

// The 6×nq Jacobian J(o) of the origin of `link`, world frame, linear rows on top:
// [ṗ_o; ω] = J q̇. Revolute columns are [z×(o−p_j); z], prismatic [z; 0]. Needs forwardKinematics.
void linkJacobian(const model::RobotModel& model, const KinematicsData& data, int link,
                  Eigen::Ref<Matrix6X> J);

// Shift a link-origin Jacobian to a point r = p − o away from the origin (thesis eq. 3.51):
// J(p) = [I −S(r); 0 I] J(o). In place.
void shiftJacobian(const Eigen::Vector3d& r_W, Eigen::Ref<Matrix6X> J);

// The 6×nq Jacobian of the point p_W (world coordinates) fixed on `link`.
void pointJacobian(const model::RobotModel& model, const KinematicsData& data, int link,
                   const Eigen::Vector3d& p_W, Eigen::Ref<Matrix6X> J);

// Only the 3×nq linear part of pointJacobian, for position-like tasks (cheaper).
void pointJacobianLinear(const model::RobotModel& model, const KinematicsData& data, int link,
                         const Eigen::Vector3d& p_W, Eigen::Ref<Eigen::Matrix<double, 3, Eigen::Dynamic>> Jv);

}  // namespace capstack::kinematics
