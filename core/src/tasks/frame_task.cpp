#include "capstack/tasks/frame_task.hpp"

#include <stdexcept>

namespace capstack::tasks {

Eigen::Vector3d rotationLog(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);  // Eigen's conversion goes through the quaternion: stable at 0 and π
  return aa.axis() * aa.angle();
}

FrameTask::FrameTask(std::string name, const model::RobotModel& model, const std::string& link, Mode mode,
                     const Eigen::Isometry3d& X_LF)
    : Task(std::move(name)), mode_(mode), link_(model.linkIndex(link)), X_LF_(X_LF), J_(6, model.nq), row_(model.nq) {
  if (link_ < 0) throw std::invalid_argument("task '" + this->name() + "': unknown link '" + link + "'");
  gain_ = 10.0;
}

const char* FrameTask::kind() const {
  switch (mode_) {
    case Mode::Position: return "position";
    case Mode::Orientation: return "orientation";
    case Mode::Pose: return "pose";
  }
  return "pose";
}

bool FrameTask::setTargetPosition(const Eigen::Vector3d& p_W, const Eigen::Vector3d& v_W) {
  if (!p_W.allFinite() || !v_W.allFinite()) return false;
  p_target_ = p_W;
  v_target_ = v_W;
  return true;
}

bool FrameTask::setTargetOrientation(const Eigen::Quaterniond& q_W, const Eigen::Vector3d& w_W) {
  if (!q_W.coeffs().allFinite() || q_W.norm() < 1e-9 || !w_W.allFinite()) return false;
  R_target_ = q_W.normalized();
  w_target_ = w_W;
  return true;
}

void FrameTask::holdCurrent(const kinematics::KinematicsData& kin) {
  const Eigen::Isometry3d X = kin.X_WL[static_cast<std::size_t>(link_)] * X_LF_;
  p_target_ = X.translation();
  R_target_ = Eigen::Quaterniond(X.linear());
  v_target_.setZero();
  w_target_.setZero();
  hold_linear_.reset();
  hold_angular_.reset();
}

bool FrameTask::setStall(const StallSettings& linear, const StallSettings& angular) {
  if (!linear.valid() || !angular.valid()) return false;
  stall_linear_ = linear;
  stall_angular_ = angular;
  if (!linear.on()) hold_linear_.reset();
  if (!angular.on()) hold_angular_.reset();
  return true;
}

void FrameTask::prepare(TaskContext& ctx) {
  X_WF_ = ctx.kin.X_WL[static_cast<std::size_t>(link_)] * X_LF_;
  const Eigen::Vector3d e_pos = p_target_ - X_WF_.translation();
  const Eigen::Vector3d e_rot = rotationLog(R_target_.toRotationMatrix() * X_WF_.linear().transpose());
  switch (mode_) {
    case Mode::Position: error_ = e_pos.norm(); break;
    case Mode::Orientation: error_ = e_rot.norm(); break;
    case Mode::Pose: error_ = std::sqrt(e_pos.squaredNorm() + e_rot.squaredNorm()); break;
  }
  if (!seen_) X_WF_prev_ = X_WF_, p_target_prev_ = p_target_, R_target_prev_ = R_target_, seen_ = true;
  const bool commanding = ctx.qdot.squaredNorm() > 0.0;
  e_pos_ = e_pos;
  e_rot_ = e_rot;
  if (mode_ != Mode::Orientation && stall_linear_.on())
    hold_linear_.update(e_pos, X_WF_.translation() - X_WF_prev_.translation(), (p_target_ - p_target_prev_).norm(), gain_,
                        commanding, ctx.dt, stall_linear_, e_pos_);
  if (mode_ != Mode::Position && stall_angular_.on())
    hold_angular_.update(e_rot, rotationLog(X_WF_.linear() * X_WF_prev_.linear().transpose()),
                         R_target_.angularDistance(R_target_prev_), gain_, commanding, ctx.dt, stall_angular_, e_rot_);
  X_WF_prev_ = X_WF_;
  p_target_prev_ = p_target_;
  R_target_prev_ = R_target_;
}

int FrameTask::addRows(TaskContext& ctx, solver::Level& level) {
  kinematics::pointJacobian(ctx.model, ctx.kin, link_, X_WF_.translation(), J_);
  const Eigen::Vector3d v_ref = v_target_ + saturate(gain_ * e_pos_, max_speed_);
  const Eigen::Vector3d w_ref = w_target_ + saturate(gain_ * e_rot_, max_angular_speed_);
  int rows = 0;
  for (int r = 0; r < 6; ++r) {
    if ((r < 3 && mode_ == Mode::Orientation) || (r >= 3 && mode_ == Mode::Position)) continue;
    row_ = J_.row(r);
    rows += level.addEquality(row_, r < 3 ? v_ref[r] : w_ref[r - 3]) >= 0;
  }
  return rows;
}

}  // namespace capstack::tasks
