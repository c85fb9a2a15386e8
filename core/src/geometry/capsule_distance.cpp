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

void closest_points_capsule_capsule_batch(std::span<const CapsuleSegment> a,
                                          std::span<const CapsuleSegment> b,
                                          std::span<SignedDistancePair> out,
                                          std::span<const Eigen::Vector3d> hints) noexcept {
  assert(a.size() == b.size() && a.size() == out.size());
  assert(hints.empty() || hints.size() == a.size());
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  const std::size_t n = out.size();
  for (std::size_t i = 0; i < n; ++i) {
    out[i] = closest_points_capsule_capsule(a[i], b[i], hints.empty() ? zero : hints[i]);
  }
}

void closest_points_capsule_pairs(std::span<const CapsuleSegment> capsules,
                                  std::span<const CapsulePairIndex> pairs,
                                  std::span<SignedDistancePair> out,
                                  std::span<const Eigen::Vector3d> hints) noexcept {
  assert(out.size() == pairs.size());
  assert(hints.empty() || hints.size() == pairs.size());
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  const std::size_t n = out.size();
  for (std::size_t k = 0; k < n; ++k) {
    assert(pairs[k].a < capsules.size() && pairs[k].b < capsules.size());
    out[k] = closest_points_capsule_capsule(capsules[pairs[k].a], capsules[pairs[k].b],
                                            hints.empty() ? zero : hints[k]);
  }
}

}  // namespace capstack::geometry
