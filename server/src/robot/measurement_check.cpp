#include "robot/measurement_check.hpp"

#include <cmath>

namespace capstack::server {

const char* MeasurementCheck::check(const Eigen::VectorXd& q, const Eigen::VectorXd* q_commanded) {
  joint_ = -1;
  value_ = 0.0;
  tracking_error_ = 0.0;
  for (int i = 0; i < model_.nq; ++i) {
    if (!std::isfinite(q[i])) {
      joint_ = i, value_ = q[i];
      return "measurement_not_finite";
    }
  }
  for (int i = 0; i < model_.nq; ++i) {
    if (q[i] < model_.q_lower[i] - limits_.limit_tolerance || q[i] > model_.q_upper[i] + limits_.limit_tolerance) {
      joint_ = i, value_ = q[i];
      return "measurement_out_of_limits";
    }
  }
  if (q_commanded == nullptr) return nullptr;
  int worst = -1;
  for (int i = 0; i < model_.nq; ++i) {
    const double e = std::abs(q[i] - (*q_commanded)[i]);
    if (e > tracking_error_) tracking_error_ = e, worst = i;
  }
  if (tracking_error_ > limits_.tracking) {
    joint_ = worst, value_ = tracking_error_;
    return "tracking_error";
  }
  return nullptr;
}

}  // namespace capstack::server
