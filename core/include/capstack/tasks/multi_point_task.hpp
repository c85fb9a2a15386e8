#pragma once
// Several weighted position targets on one level, for skeleton teleoperation (wrists and elbows
// following the operator). Point i adds  w_i Jv_i q̇ = w_i (k (p*_i − p_i) + v*_i)  while it has a
// target; a point without a target (never set, or cleared) adds no rows.

#include "capstack/tasks/task.hpp"

#include <vector>

namespace capstack::tasks {

class MultiPointTask final : public Task {
 public:
  struct Point {
    std::string name;  // e.g. "right_wrist"
    int link = -1;
    Eigen::Vector3d p_L = Eigen::Vector3d::Zero();  // the point in the link frame
    double weight = 1.0;
  };
  // Throws std::invalid_argument on an unknown link, a duplicate name or a negative weight.
  MultiPointTask(std::string name, const model::RobotModel& model, std::vector<Point> points);

  const char* kind() const override { return "multi_point"; }
  int maxRows() const override { return 3 * static_cast<int>(points_.size()); }
  void prepare(TaskContext& ctx) override;
  int addRows(TaskContext& ctx, solver::Level& level) override;

  const std::vector<Point>& points() const { return points_; }
  int findPoint(const std::string& point_name) const;  // -1 when absent
  bool setTarget(int point, const Eigen::Vector3d& p_W, const Eigen::Vector3d& v_W = Eigen::Vector3d::Zero());
  void clearTarget(int point);
  bool setWeight(int point, double w);
  bool hasTarget(int point) const { return has_target_[static_cast<std::size_t>(point)] != 0; }
  const Eigen::Vector3d& target(int point) const { return targets_[static_cast<std::size_t>(point)]; }
  const Eigen::Vector3d& targetVelocity(int point) const { return velocities_[static_cast<std::size_t>(point)]; }
  // Current world position of a point (after prepare()).
  const Eigen::Vector3d& position(int point) const { return current_[static_cast<std::size_t>(point)]; }

 private:
  std::vector<Point> points_;
  std::vector<Eigen::Vector3d> targets_, velocities_, current_;
  std::vector<char> has_target_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> J_;
  Eigen::RowVectorXd row_;
};

}  // namespace capstack::tasks
