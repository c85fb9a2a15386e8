#pragma once
// Tasks in joint space.
//
// JointLimitTask: one double bound per joint that keeps position, velocity and acceleration
// limits together and stays feasible (viable) tick after tick:
//   position (thesis eq. 5.4 and 5.5):  (q_min − q)/(k Δt) ≤ q̇ ≤ (q_max − q)/(k Δt), k ≥ 1
//   velocity:                           |q̇| ≤ s·q̇_max
//   braking (viability, after Del Prete, RA-L 2018): the joint can still stop before its limit
//   at a_max:  q̇ Δt + q̇²/(2 a_max) ≤ q_max − q, i.e.
//       q̇ ≤ −a_max Δt + sqrt(a_max² Δt² + 2 a_max (q_max − q))        (and mirrored below)
//   acceleration:  q̇_prev − a_max Δt ≤ q̇ ≤ q̇_prev + a_max Δt
// The first three give an interval that the last one clips: when they disagree (after a reset, a
// hold or a limit changed at run time) the acceleration limit wins and the joint brakes towards
// the interval at a_max (the bounds are never empty). From a state that met the braking bound,
// the next tick's braking bound is always within a_max Δt, so braking never has to give way.
// Outside the position limits the
// position bounds point back inside. Joints without finite limits get velocity and acceleration
// bounds only.
//
// PostureTask (thesis eq. 5.6, the lowest level): W q̇ = W k (q_ref − q) with diagonal weights W;
// with k = 0 it is the thesis's joint weighting W q̇ = 0, minimising weighted joint speed.

#include "capstack/tasks/stall_hold.hpp"
#include "capstack/tasks/task.hpp"

namespace capstack::tasks {

class JointLimitTask final : public Task {
 public:
  // velocity_scale scales the URDF velocity limits (0 < s ≤ 1), e.g. for a slower demo.
  explicit JointLimitTask(std::string name, const model::RobotModel& model, double velocity_scale = 1.0);
  const char* kind() const override { return "joint_limits"; }
  int maxRows() const override { return static_cast<int>(lower_.size()); }
  void prepare(TaskContext& ctx) override;
  int addRows(TaskContext& ctx, solver::Level& level) override;
  bool setVelocityScale(double s);  // false unless 0 < s ≤ 1
  double velocityScale() const { return velocity_scale_; }

 private:
  Eigen::VectorXd lower_, upper_;
  double velocity_scale_ = 1.0;
};

class PostureTask final : public Task {
 public:
  // Weights default to 1, the reference to the model's neutral configuration, k to 0.
  PostureTask(std::string name, const model::RobotModel& model);
  const char* kind() const override { return "posture"; }
  int maxRows() const override { return static_cast<int>(weights_.size()); }
  void prepare(TaskContext& ctx) override;
  int addRows(TaskContext& ctx, solver::Level& level) override;

  // Return false (and change nothing) on a size mismatch, non-finite values or negative weights.
  bool setWeights(const Eigen::VectorXd& w);
  bool setReference(const Eigen::VectorXd& q_ref);
  const Eigen::VectorXd& weights() const { return weights_; }
  const Eigen::VectorXd& reference() const { return q_ref_; }

  // When the posture counts as stalled against the levels above it (stall_hold.hpp): its weighted
  // joint-space speed towards the reference [rad/s] and the time [s]. The held-back part shrinks
  // as the robot moves (by its weighted joint-space motion), so the posture returns once the
  // robot is moved again. Rejects negative or non-finite speeds, time ≤ 0.
  bool setStall(const StallSettings& s);
  const StallSettings& stall() const { return stall_; }
  bool stalled() const { return hold_.holding(); }

 private:
  Eigen::VectorXd weights_, q_ref_;
  Eigen::RowVectorXd row_;
  StallSettings stall_;  // off
  StallHold hold_;
  Eigen::VectorXd q_prev_, e_, moved_, e_ref_;
  bool seen_ = false;
};

}  // namespace capstack::tasks
