#include "capstack/controller/motion_stats.hpp"

#include <cmath>

namespace capstack::controller {

MotionStats::MotionStats(const Eigen::VectorXd& a_max, double chatter_speed)
    : a_max_(a_max), prev_(Eigen::VectorXd::Zero(a_max.size())), chatter_speed_(chatter_speed) {}

void MotionStats::observe(const Eigen::VectorXd& qdot, double dt) {
  bool reversal = false;
  for (Eigen::Index i = 0; i < prev_.size() && i < qdot.size(); ++i) {
    const double accel = std::abs(qdot[i] - prev_[i]) / dt;
    if (accel > max_accel_) {
      max_accel_ = accel;
      max_accel_joint_ = static_cast<int>(i);
    }
    max_ratio_ = std::max(max_ratio_, accel / a_max_[i]);
    reversal = reversal ||
               (qdot[i] * prev_[i] < 0.0 && std::abs(qdot[i]) > chatter_speed_ && std::abs(prev_[i]) > chatter_speed_);
    prev_[i] = qdot[i];
  }
  ++ticks_;
  if (reversal) ++chatter_ticks_;
}

}  // namespace capstack::controller
