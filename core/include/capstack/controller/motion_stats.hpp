#pragma once
// How a servo would judge a stream of joint velocity commands: the largest joint acceleration
// |q̇ₖ − q̇ₖ₋₁|/Δt (absolute and relative to the joint's a_max) and the chatter count, ticks in
// which some joint reverses with |q̇| above a threshold on both sides. Fed once per tick; no
// allocation after construction.

#include <Eigen/Core>

#include <cstdint>

namespace capstack::controller {

class MotionStats {
 public:
  explicit MotionStats(const Eigen::VectorXd& a_max, double chatter_speed = 0.5);

  void observe(const Eigen::VectorXd& qdot, double dt);

  std::uint64_t ticks() const { return ticks_; }
  std::uint64_t chatterTicks() const { return chatter_ticks_; }
  double maxAcceleration() const { return max_accel_; }         // [rad/s²] (m/s² for prismatic)
  int maxAccelerationJoint() const { return max_accel_joint_; }  // q index, -1 before the first tick
  double maxAccelerationRatio() const { return max_ratio_; }    // max over joints of |q̈|/a_max

 private:
  Eigen::VectorXd a_max_, prev_;
  double chatter_speed_;
  std::uint64_t ticks_ = 0, chatter_ticks_ = 0;
  double max_accel_ = 0.0, max_ratio_ = 0.0;
  int max_accel_joint_ = -1;
};

}  // namespace capstack::controller
