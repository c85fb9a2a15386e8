#pragma once
// Reference distances for tests, independent of the kernels under test: the distance from a point
// moving along a segment to a convex set is convex in the segment parameter, so a golden-section
// search of it (in long double) gives segment–segment, segment–box, … distances to rounding.
#include <Eigen/Core>

#include <algorithm>
#include <cmath>

namespace capstack::test {

using LD = long double;
using V3L = Eigen::Matrix<long double, 3, 1>;

// min over s ∈ [0, 1] of a convex f(s), by golden section (both ends included).
template <class F>
LD minConvexOnUnit(F f, int iterations = 200) {
  const LD k = (std::sqrt(5.0L) - 1) / 2;
  LD lo = 0, hi = 1, x1 = hi - k, x2 = lo + k, f1 = f(x1), f2 = f(x2);
  for (int i = 0; i < iterations; ++i) {
    if (f1 <= f2) {
      hi = x2, x2 = x1, f2 = f1, x1 = hi - k * (hi - lo), f1 = f(x1);
    } else {
      lo = x1, x1 = x2, f1 = f2, x2 = lo + k * (hi - lo), f2 = f(x2);
    }
  }
  const LD at0 = f(LD{0}), at1 = f(LD{1});
  return std::min({at0, at1, f1, f2});
}

inline LD pointSegment(const V3L& p, const V3L& a, const V3L& b) {
  const V3L d = b - a;
  const LD dd = d.squaredNorm();
  const LD t = dd > 0 ? std::clamp((p - a).dot(d) / dd, 0.0L, 1.0L) : 0.0L;
  return (a + t * d - p).norm();
}

inline double pointSegment(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return static_cast<double>(pointSegment(V3L(p.cast<LD>()), V3L(a.cast<LD>()), V3L(b.cast<LD>())));
}

// Distance between the segments [p0, q0] and [p1, q1].
inline double segmentSegment(const Eigen::Vector3d& p0, const Eigen::Vector3d& q0, const Eigen::Vector3d& p1,
                             const Eigen::Vector3d& q1, int iterations = 200) {
  const V3L a = p0.cast<LD>(), d = q0.cast<LD>() - a, b0 = p1.cast<LD>(), b1 = q1.cast<LD>();
  return static_cast<double>(minConvexOnUnit([&](LD s) { return pointSegment(V3L(a + s * d), b0, b1); }, iterations));
}

}  // namespace capstack::test
