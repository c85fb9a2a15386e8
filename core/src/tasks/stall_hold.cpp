#include "capstack/tasks/stall_hold.hpp"

#include <algorithm>

namespace capstack::tasks {

void StallHold::update(const Eigen::Ref<const Eigen::VectorXd>& e, const Eigen::Ref<const Eigen::VectorXd>& moved,
                       double released, double gain, bool commanding, double dt, const StallSettings& s,
                       Eigen::Ref<Eigen::VectorXd> e_ref) {
  if (const double n = offset_.norm(); n > 0.0) offset_ *= std::max(n - released, 0.0) / n;
  e_ref = e - offset_;
  const double n = e_ref.norm();
  // Stalled: the reference asks for a speed the task does not make towards it.
  const bool asks = gain * n > 2.0 * s.speed;
  if (s.speed > 0.0 && commanding && asks && moved.dot(e_ref) < s.speed * dt * n) {
    stalled_for_ += dt;
    if (stalled_for_ >= s.time) {
      offset_ = e;
      e_ref.setZero();
      stalled_for_ = 0.0;
    }
  } else {
    stalled_for_ = 0.0;
  }
}

}  // namespace capstack::tasks
