#pragma once
// Gaze: keep an axis of a link pointing at a point (thesis ch. 8: the head tracks an object, the
// hand turns towards the object to grasp). With u the axis in the world, o its origin and
// v = (t − o)/|t − o| the unit direction to the target t, the error is e = v − u and
//   ė = v̇ − u̇ = [−(I − v vᵀ)/|t − o| · Jv(o) + S(u) Jω] q̇ = −k e      (3 rows, rank ≤ 2)
// which turns the axis and also accounts for the origin moving.

#include "capstack/tasks/task.hpp"

namespace capstack::tasks {

class GazeTask final : public Task {
 public:
  // axis_L: unit axis in the link frame (normalised here); origin_L: the point the axis starts at.
  // Throws std::invalid_argument for an unknown link or a zero axis.
  GazeTask(std::string name, const model::RobotModel& model, const std::string& link,
           const Eigen::Vector3d& axis_L, const Eigen::Vector3d& origin_L = Eigen::Vector3d::Zero());

  const char* kind() const override { return "gaze"; }
  int maxRows() const override { return 3; }
  void prepare(TaskContext& ctx) override;
  int addRows(TaskContext& ctx, solver::Level& level) override;

  bool setTarget(const Eigen::Vector3d& t_W);  // false on non-finite input
  const Eigen::Vector3d& target() const { return target_; }
  int link() const { return link_; }
  // Angle between the axis and the direction to the target after prepare() [rad].
  double angleError() const { return angle_; }

 private:
  int link_;
  Eigen::Vector3d axis_L_, origin_L_;
  Eigen::Vector3d target_ = Eigen::Vector3d(1.0, 0.0, 0.0);
  Eigen::Vector3d u_ = Eigen::Vector3d::UnitX(), v_ = Eigen::Vector3d::UnitX(), o_ = Eigen::Vector3d::Zero();
  double rho_ = 1.0, angle_ = 0.0;
  kinematics::Matrix6X J_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> G_;
  Eigen::RowVectorXd row_;
};

}  // namespace capstack::tasks
