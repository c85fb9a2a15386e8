#include "capstack/tasks/gaze_task.hpp"

#include <cmath>
#include <stdexcept>

namespace capstack::tasks {

GazeTask::GazeTask(std::string name, const model::RobotModel& model, const std::string& link,
                   const Eigen::Vector3d& axis_L, const Eigen::Vector3d& origin_L)
    : Task(std::move(name)), link_(model.linkIndex(link)), axis_L_(axis_L), origin_L_(origin_L),
      J_(6, model.nq), G_(3, model.nq), row_(model.nq) {
  if (link_ < 0) throw std::invalid_argument("task '" + this->name() + "': unknown link '" + link + "'");
  if (!axis_L.allFinite() || axis_L.norm() < 1e-9) throw std::invalid_argument("task '" + this->name() + "': zero gaze axis");
  if (!origin_L.allFinite()) throw std::invalid_argument("task '" + this->name() + "': non-finite gaze origin");
  axis_L_.normalize();
  gain_ = 5.0;
}

bool GazeTask::setTarget(const Eigen::Vector3d& t_W) {
  if (!t_W.allFinite()) return false;
  target_ = t_W;
  return true;
}

void GazeTask::prepare(TaskContext& ctx) {
  const Eigen::Isometry3d& X = ctx.kin.X_WL[static_cast<std::size_t>(link_)];
  u_ = X.linear() * axis_L_;
  o_ = X * origin_L_;
  const Eigen::Vector3d d = target_ - o_;
  rho_ = d.norm();
  // A target at the origin has no direction: keep the axis (no error).
  v_ = rho_ > 1e-6 ? Eigen::Vector3d(d / rho_) : u_;
  angle_ = std::atan2(u_.cross(v_).norm(), u_.dot(v_));
  error_ = angle_;
}

int GazeTask::addRows(TaskContext& ctx, solver::Level& level) {
  kinematics::pointJacobian(ctx.model, ctx.kin, link_, o_, J_);
  Eigen::Matrix3d S_u;
  S_u << 0, -u_.z(), u_.y(), u_.z(), 0, -u_.x(), -u_.y(), u_.x(), 0;
  const Eigen::Matrix3d P = (Eigen::Matrix3d::Identity() - v_ * v_.transpose()) / std::max(rho_, 1e-6);
  G_.noalias() = S_u * J_.bottomRows<3>();
  G_.noalias() -= P * J_.topRows<3>();
  const Eigen::Vector3d rhs = saturate(-gain_ * (v_ - u_), max_angular_speed_);  // u̇ of the axis, ~rad/s
  int rows = 0;
  for (int r = 0; r < 3; ++r) {
    row_ = G_.row(r);
    rows += level.addEquality(row_, rhs[r]) >= 0;
  }
  return rows;
}

}  // namespace capstack::tasks
