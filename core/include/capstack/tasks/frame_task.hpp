#pragma once
// Position, orientation and pose tasks on a frame fixed to a link: one mechanism, three modes.
//   position:     Jv q̇ = k (p* − p) + v*              (3 rows)
//   orientation:  Jω q̇ = k log(R* Rᵀ) + ω*            (3 rows, log map, world frame)
//   pose:         both, linear rows first             (6 rows)
// The error in the reference is less the part a constraint keeps the frame from reducing once it
// has stalled (stall_hold.hpp); error() reports the whole error.
// p, R are the frame's pose in the world; the frame is X_LF on link L.

#include "capstack/tasks/stall_hold.hpp"
#include "capstack/tasks/task.hpp"

namespace capstack::tasks {

class FrameTask final : public Task {
 public:
  enum class Mode { Position, Orientation, Pose };

  // Throws std::invalid_argument for an unknown link. The target starts at the world origin:
  // call holdCurrent() to hold the frame where it is until a target arrives.
  FrameTask(std::string name, const model::RobotModel& model, const std::string& link, Mode mode,
            const Eigen::Isometry3d& X_LF = Eigen::Isometry3d::Identity());

  const char* kind() const override;
  int maxRows() const override { return mode_ == Mode::Pose ? 6 : 3; }
  void prepare(TaskContext& ctx) override;
  int addRows(TaskContext& ctx, solver::Level& level) override;

  Mode mode() const { return mode_; }
  int link() const { return link_; }
  const Eigen::Isometry3d& frameInLink() const { return X_LF_; }

  // Targets in the world frame; velocities are feed-forward terms (default zero).
  // Return false (and change nothing) on non-finite input.
  bool setTargetPosition(const Eigen::Vector3d& p_W, const Eigen::Vector3d& v_W = Eigen::Vector3d::Zero());
  bool setTargetOrientation(const Eigen::Quaterniond& q_W, const Eigen::Vector3d& w_W = Eigen::Vector3d::Zero());
  const Eigen::Vector3d& targetPosition() const { return p_target_; }
  const Eigen::Quaterniond& targetOrientation() const { return R_target_; }
  const Eigen::Vector3d& targetVelocity() const { return v_target_; }
  const Eigen::Vector3d& targetAngularVelocity() const { return w_target_; }
  // The frame's current pose (after prepare()).
  const Eigen::Isometry3d& current() const { return X_WF_; }
  // Set the target to the current pose (after forwardKinematics on kin).
  void holdCurrent(const kinematics::KinematicsData& kin);

  // When the frame counts as stalled against a constraint (linear [m/s], angular [rad/s] and the
  // time [s]); speeds of 0 switch that part off. Rejects negative or non-finite values, time ≤ 0.
  bool setStall(const StallSettings& linear, const StallSettings& angular);
  const StallSettings& linearStall() const { return stall_linear_; }
  const StallSettings& angularStall() const { return stall_angular_; }
  // Whether part of the error is held back because the frame stalled (after prepare()).
  bool stalled() const { return hold_linear_.holding() || hold_angular_.holding(); }

 private:
  Mode mode_;
  int link_;
  Eigen::Isometry3d X_LF_;
  Eigen::Vector3d p_target_ = Eigen::Vector3d::Zero(), v_target_ = Eigen::Vector3d::Zero();
  Eigen::Quaterniond R_target_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d w_target_ = Eigen::Vector3d::Zero();
  Eigen::Isometry3d X_WF_ = Eigen::Isometry3d::Identity();
  Eigen::Vector3d e_pos_ = Eigen::Vector3d::Zero(), e_rot_ = Eigen::Vector3d::Zero();  // in the reference
  StallSettings stall_linear_, stall_angular_;  // off
  StallHold hold_linear_, hold_angular_;
  bool seen_ = false;  // a previous prepare() to compare with
  Eigen::Isometry3d X_WF_prev_ = Eigen::Isometry3d::Identity();
  Eigen::Vector3d p_target_prev_ = Eigen::Vector3d::Zero();
  Eigen::Quaterniond R_target_prev_ = Eigen::Quaterniond::Identity();
  kinematics::Matrix6X J_;
  Eigen::RowVectorXd row_;  // contiguous copy of one Jacobian row (a strided Ref would allocate)
};

// log(R) as a rotation vector (axis · angle), robust near 0 and π.
Eigen::Vector3d rotationLog(const Eigen::Matrix3d& R);

}  // namespace capstack::tasks
