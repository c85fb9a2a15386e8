#include "capstack/retargeting/one_euro_filter.hpp"

#include <cmath>
#include <numbers>

namespace capstack::retargeting {
namespace {

double alpha(double cutoff, double dt) {
  const double tau = 1.0 / (2.0 * std::numbers::pi * cutoff);
  return 1.0 / (1.0 + tau / dt);
}

}  // namespace

Eigen::Vector3d OneEuroFilter::filter(const Eigen::Vector3d& x, double t) {
  if (!initialised_) {
    x_prev_ = x;
    dx_prev_.setZero();
    t_prev_ = t;
    initialised_ = true;
    return x;
  }
  if (!(t > t_prev_)) return x_prev_;  // a duplicate or out-of-order sample changes nothing
  const double dt = t - t_prev_;
  const Eigen::Vector3d dx = (x - x_prev_) / dt;
  const double ad = alpha(params_.derivative_cutoff, dt);
  dx_prev_ = ad * dx + (1.0 - ad) * dx_prev_;
  const double cutoff = params_.min_cutoff + params_.beta * dx_prev_.norm();
  const double a = alpha(cutoff, dt);
  x_prev_ = a * x + (1.0 - a) * x_prev_;
  t_prev_ = t;
  return x_prev_;
}

}  // namespace capstack::retargeting
