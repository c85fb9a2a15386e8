// Closest points between two 3-D line segments: the raw kernel behind the capsule distance
// (Knese 2014, section 3.1.3, eqs. 3.5-3.13), on plain doubles so that it can be used on Eigen
// vectors (via .data()), on struct-of-arrays batches, or on anything else holding 3 contiguous
// doubles. Header-inline so that callers in hot loops can inline it; no allocation, no exceptions.
//
// Robustness beyond the textbook (Cramer's rule with det = |dA|^2 |dB|^2 - (dA.dB)^2):
//  * The line-line parameter uses the cross-product form s = ((dB x r) . n) / |n|^2, n = dA x dB.
//    When the segments are within ~0.6 degrees of parallel, n is recomputed with an error-free
//    difference of products (fma), so the relative error of n stays ~eps at any angle instead
//    of ~eps / sin(angle) (and ~eps / sin^2(angle) for the det = ac - b^2 form). Together with
//    the clamping order below, the distance stays accurate down to sin(angle) = kParallelSine
//    (about one ulp of direction for unit-length segments); below it the segments are treated
//    as parallel.
//  * Parallel (and anti-parallel) segments: s is the midpoint of the overlap of A with the
//    projection of B onto A's line (or the nearest end point if they do not overlap). This is
//    deterministic and continuous while the segments slide along each other.
//  * Zero-length segments (points / spheres) are handled explicitly.
//  * The connecting vector is computed as (pA - pB) + s dA - t dB, i.e. from differences of the
//    inputs, so its accuracy depends on the size of the configuration, not on how far it is
//    from the frame origin.
// Accuracy (tested against long-double references, geometry_segment_test):
//   |distance - exact| <= 1e-15 * S,  S = |pA - pB| + |qA - pA| + |qB - pB|
// (largest measured: 2.9e-16 * S), independent of how far the segments are from the origin:
// e.g. <= 1e-15 m for metre-sized configurations at 1e3 m from the origin.
#pragma once

#include <cmath>
#include <limits>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

// The kernels are meant to be inlined into hot loops; GCC's size heuristics otherwise refuse.
#if defined(__GNUC__)
#define CAPSTACK_GEOMETRY_INLINE inline __attribute__((always_inline))
#else
#define CAPSTACK_GEOMETRY_INLINE inline
#endif

namespace capstack::geometry {

// Below this sine of the angle between the segments they are treated as parallel. The extra
// distance error this choice can introduce is <= kParallelSine * min(|dA|, |dB|).
inline constexpr double kParallelSine = 1e-16;

// Result of closest_points_segment_segment(). Units are those of the inputs (m).
struct SegmentClosestPoints {
  double s = 0.0;         // parameter of the closest point on A: A(s) = pA + s (qA - pA), s in [0, 1]
  double t = 0.0;         // parameter of the closest point on B: B(t) = pB + t (qB - pB), t in [0, 1]
  double v[3] = {0.0, 0.0, 0.0};  // A(s) - B(t) (points from B to A)
  double distance = 0.0;  // |v| >= 0
  bool parallel = false;  // treated as parallel, or at least one segment has zero length
};

namespace detail {

inline double dot3(const double* a, const double* b) noexcept {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

inline void cross3(const double* a, const double* b, double* out) noexcept {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

// a x b with each component correctly rounded up to ~1.5 ulp (Kahan's difference of products).
// Out of line: it is only needed for nearly parallel segments.
void cross3_accurate(const double* a, const double* b, double* out) noexcept;

// Clamp to [0, 1]; NaN maps to 0 so the result is always a valid parameter. Branch-free:
// the clamping pattern is data dependent and mispredicts badly as a branch.
inline double clamp01(double x) noexcept {
#if defined(__SSE2__)
  // maxsd returns its second operand when the first is NaN.
  const __m128d lo = _mm_max_sd(_mm_set_sd(x), _mm_setzero_pd());
  return _mm_cvtsd_f64(_mm_min_sd(lo, _mm_set_sd(1.0)));
#else
  const double y = 0.0 < x ? x : 0.0;
  return y < 1.0 ? y : 1.0;
#endif
}

// Segments this close to parallel get the error-free cross product (sin^2 of ~0.57 degrees).
inline constexpr double kAccurateCrossSine2 = 1e-4;
// Squared lengths at or below this are points (below it, divisions could overflow or underflow).
inline constexpr double kMinSquaredLength = std::numeric_limits<double>::min();

}  // namespace detail

// A segment prepared for many queries: origin p, direction d = q - p, |d|^2 and 1/|d|^2 (0 for
// a point). A caller that meets each segment in many pairs (a collision matrix) prepares it once.
struct PreparedSegment {
  double p[3] = {0.0, 0.0, 0.0};
  double d[3] = {0.0, 0.0, 0.0};
  double dd = 0.0;
  double inv_dd = 0.0;
};

// Straight-line code throughout (no loops over x, y, z): GCC -O2 keeps short loops rolled and
// puts their operands on the stack, and reloading them as pairs then stalls store forwarding.
CAPSTACK_GEOMETRY_INLINE PreparedSegment prepare_segment(const double* p, const double* q) noexcept {
  PreparedSegment s;
  s.p[0] = p[0], s.p[1] = p[1], s.p[2] = p[2];
  s.d[0] = q[0] - p[0], s.d[1] = q[1] - p[1], s.d[2] = q[2] - p[2];
  s.dd = s.d[0] * s.d[0] + s.d[1] * s.d[1] + s.d[2] * s.d[2];
  s.inv_dd = s.dd > detail::kMinSquaredLength ? 1.0 / s.dd : 0.0;
  return s;
}

namespace detail {

// s, t for segments outside the general position: a point, or within ~0.6 degrees of parallel
// (error-free cross product, then parallel or not). d = dA.r, e = dB.r, b = dA.dB with
// r = pA - pB. Returns true when treated as parallel (or a point). Out of line: rare, and keeping
// it out keeps the general path short.
bool degenerate_segment_parameters(const PreparedSegment& A, const PreparedSegment& B, double d, double e, double b,
                                   double& s, double& t) noexcept;

}  // namespace detail

// Closest points between prepared segments A and B (same frame). The returned s, t are always in
// [0, 1]; for ties (parallel overlap) the choice is the one described at the top of this file.
CAPSTACK_GEOMETRY_INLINE SegmentClosestPoints closest_points_segment_segment(const PreparedSegment& A,
                                                                             const PreparedSegment& B) noexcept {
  using detail::clamp01;
  const double ax = A.d[0], ay = A.d[1], az = A.d[2];
  const double bx = B.d[0], by = B.d[1], bz = B.d[2];
  const double rx = A.p[0] - B.p[0], ry = A.p[1] - B.p[1], rz = A.p[2] - B.p[2];
  const double a = A.dd;
  const double c = B.dd;
  const double d = ax * rx + ay * ry + az * rz;
  const double e = bx * rx + by * ry + bz * rz;
  const double b = ax * bx + ay * by + az * bz;
  // n = dA x dB
  const double nx = ay * bz - az * by, ny = az * bx - ax * bz, nz = ax * by - ay * bx;
  const double nn = nx * nx + ny * ny + nz * nz;
  SegmentClosestPoints out;
  double s = 0.0;
  double t = 0.0;
  if (__builtin_expect(a > detail::kMinSquaredLength && c > detail::kMinSquaredLength &&
                           nn > detail::kAccurateCrossSine2 * (a * c), 1)) {
    // Closest point of A's line to B's line, clamped; then B's closest to it, clamped; then
    // A's closest to that, clamped. This is Ericson's (2005, 5.1.9) case analysis without
    // branches: the last step reproduces s whenever B's point was not clamped (the optimum
    // is then already on A's optimality line), and is his re-projection when it was. Exact
    // for this convex problem; branch-free because the clamping pattern is unpredictable.
    // w = dB x r
    const double wx = by * rz - bz * ry, wy = bz * rx - bx * rz, wz = bx * ry - by * rx;
    s = clamp01((wx * nx + wy * ny + wz * nz) / nn);
    t = clamp01((e + b * s) * B.inv_dd);
    s = clamp01((b * t - d) * A.inv_dd);
  } else {
    out.parallel = detail::degenerate_segment_parameters(A, B, d, e, b, s, t);
  }
  out.s = s;
  out.t = t;
  out.v[0] = rx + s * ax - t * bx;
  out.v[1] = ry + s * ay - t * by;
  out.v[2] = rz + s * az - t * bz;
  out.distance = std::sqrt(out.v[0] * out.v[0] + out.v[1] * out.v[1] + out.v[2] * out.v[2]);
  return out;
}

// Closest points between segment A = [pA, qA] and segment B = [pB, qB].
// Inputs: pointers to 3 doubles each (x, y, z), all in the same frame, finite. Segments may have
// zero length.
CAPSTACK_GEOMETRY_INLINE SegmentClosestPoints closest_points_segment_segment(const double* pA, const double* qA,
                                                                             const double* pB,
                                                                             const double* qB) noexcept {
  return closest_points_segment_segment(prepare_segment(pA, qA), prepare_segment(pB, qB));
}

}  // namespace capstack::geometry
