#include "capstack/geometry/capsule_distance.hpp"

#include <Eigen/Geometry>
#include <cassert>
#include <cmath>

namespace capstack::geometry {
namespace detail {
namespace {

// Unit vector perpendicular to unit u: the hint's component perpendicular to u if it has one,
// else u x (the coordinate axis least aligned with u).
Eigen::Vector3d perpendicular_to(const Eigen::Vector3d& u, const Eigen::Vector3d& hint) {
  const Eigen::Vector3d h_perp = hint - hint.dot(u) * u;
  const double hn = hint.norm();
  if (hn > 0.0 && h_perp.norm() > 1e-9 * hn) return h_perp.normalized();
  Eigen::Index k = 0;
  u.cwiseAbs().minCoeff(&k);
  return u.cross(Eigen::Vector3d::Unit(k)).normalized();
}

}  // namespace

Eigen::Vector3d fallback_normal(const double* dA, const double* dB,
                                const Eigen::Vector3d& hint) noexcept {
  const Eigen::Map<const Eigen::Vector3d> a(dA);
  const Eigen::Map<const Eigen::Vector3d> b(dB);
  const double aa = a.squaredNorm();
  const double bb = b.squaredNorm();
  Eigen::Vector3d n;
  Eigen::Vector3d cross;
  cross3_accurate(dA, dB, cross.data());
  if (aa > kMinSquaredLength && bb > kMinSquaredLength &&
      cross.squaredNorm() > kParallelSine * kParallelSine * aa * bb) {
    n = cross.normalized();
  } else if (aa > kMinSquaredLength || bb > kMinSquaredLength) {
    const Eigen::Vector3d u = (aa >= bb ? a : b).normalized();
    n = perpendicular_to(u, hint);
  } else {
    const double hn = hint.norm();
    n = hn > 0.0 ? Eigen::Vector3d(hint / hn) : Eigen::Vector3d::UnitZ();
  }
  if (n.dot(hint) < 0.0) n = -n;
  return n;
}

}  // namespace detail

}  // namespace capstack::geometry
