// Signed distance and witness points between two capsules (Knese 2014, section 3.1.3): closest
// points of the two centre segments, then shifted along the unit connecting vector by the radii.
// Unlike eq. 3.15 as printed, the shift uses the *unit* vector and each point moves towards the
// other capsule: p_WA = cA - rA n, p_WB = cB + rB n with n pointing from B to A.
//
// The normal always comes from the centre segments, so it keeps its direction through contact
// and penetration (d < 0): the witness points then cross over (p_WA is inside B) and
// p_WA - p_WB = d * nhat_BA_W still holds. Hence for the velocity damper
//   d_dot = nhat_BA_W . (v_A - v_B)  with v_A, v_B the velocities of p_WA, p_WB.
//
// When the centre segments touch or cross (segment distance <= kNormalTolerance * size of the
// configuration) the connecting vector has no direction. The normal is then chosen as:
//   * crossing, non-parallel segments: +-normalize(dA x dB) (perpendicular to both);
//   * parallel / collinear, or one segment a point: the hint projected perpendicular to the
//     segment, else a fixed perpendicular of the segment direction;
//   * two coincident points: the hint, else +z.
// and its sign is flipped to agree with the hint (n . hint >= 0). Pass the previous tick's
// nhat_BA_W as hint to keep the normal continuous through such configurations.
// normal_well_defined is false in all these cases.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>

#include "capstack/geometry/segment_distance.hpp"
#include "capstack/geometry/shapes.hpp"

namespace capstack::geometry {

// Segment distances at or below kNormalTolerance * sqrt(|pA - pB|^2 + |dA|^2 + |dB|^2) count as
// "touching centre lines" (normal from the fallback rule). At this size the rounding error of the
// connecting vector is ~1e-3 of its length, so the direction of longer vectors is trustworthy.
inline constexpr double kNormalTolerance = 1e-12;

// Signed distance between two objects A and B, everything expressed in the frame W of the
// inputs. Units: m.
struct SignedDistancePair {
  double distance = 0.0;  // signed distance, negative when penetrating
  Eigen::Vector3d p_WA = Eigen::Vector3d::Zero();       // witness point on A's surface
  Eigen::Vector3d p_WB = Eigen::Vector3d::Zero();       // witness point on B's surface
  Eigen::Vector3d nhat_BA_W = Eigen::Vector3d::UnitZ();  // unit normal, from B towards A
  double s = 0.0;  // parameter of the closest point on A's centre segment: p0 + s (p1 - p0)
  double t = 0.0;  // same on B's centre segment (0 if B is not a capsule/sphere)
  bool normal_well_defined = false;  // false: normal chosen by the fallback rule above
};

namespace detail {

// The fallback rule above. dA, dB: segment directions (may be zero); hint: any vector (zero =
// none). Returns a unit vector.
Eigen::Vector3d fallback_normal(const double* dA, const double* dB,
                                const Eigen::Vector3d& hint) noexcept;

// Fills `out` from the centre-segment result: seg was computed for A = [a0, a0 + dA] and
// B = [b0, b0 + dB].
CAPSTACK_GEOMETRY_INLINE void finish_capsule_pair(const SegmentClosestPoints& seg, const double* a0,
                                                  const double* dA, double rA, const double* b0, const double* dB,
                                                  double rB, const Eigen::Vector3d& hint,
                                                  SignedDistancePair& out) noexcept {
  const double rx = a0[0] - b0[0], ry = a0[1] - b0[1], rz = a0[2] - b0[2];
  const double scale2 = (rx * rx + ry * ry + rz * rz) + (dA[0] * dA[0] + dA[1] * dA[1] + dA[2] * dA[2]) +
                        (dB[0] * dB[0] + dB[1] * dB[1] + dB[2] * dB[2]);
  double nx, ny, nz;
  if (__builtin_expect(seg.distance * seg.distance > kNormalTolerance * kNormalTolerance * scale2, 1)) {
    const double inv = 1.0 / seg.distance;
    nx = seg.v[0] * inv, ny = seg.v[1] * inv, nz = seg.v[2] * inv;
    out.normal_well_defined = true;
  } else {
    const Eigen::Vector3d n = fallback_normal(dA, dB, hint);
    nx = n.x(), ny = n.y(), nz = n.z();
    out.normal_well_defined = false;
  }
  const double s = seg.s, t = seg.t;
  out.nhat_BA_W = Eigen::Vector3d(nx, ny, nz);
  out.distance = seg.distance - rA - rB;
  out.p_WA = Eigen::Vector3d((a0[0] + s * dA[0]) - rA * nx, (a0[1] + s * dA[1]) - rA * ny, (a0[2] + s * dA[2]) - rA * nz);
  out.p_WB = Eigen::Vector3d((b0[0] + t * dB[0]) + rB * nx, (b0[1] + t * dB[1]) + rB * ny, (b0[2] + t * dB[2]) + rB * nz);
  out.s = s;
  out.t = t;
}

}  // namespace detail

// Signed distance between capsules given as prepared centre segments with radii, in one frame W
// (the collision matrix prepares each capsule once per tick). nhat_hint_W as below.
CAPSTACK_GEOMETRY_INLINE SignedDistancePair closest_points_capsule_capsule(
    const PreparedSegment& a, double radius_a, const PreparedSegment& b, double radius_b,
    const Eigen::Vector3d& nhat_hint_W = Eigen::Vector3d::Zero()) noexcept {
  const SegmentClosestPoints seg = closest_points_segment_segment(a, b);
  SignedDistancePair out;
  detail::finish_capsule_pair(seg, a.p, a.d, radius_a, b.p, b.d, radius_b, nhat_hint_W, out);
  return out;
}

// Signed distance between capsules A and B given in the same frame W.
// Preconditions: finite coordinates, radii >= 0. nhat_hint_W: optional (zero = none), see top.
CAPSTACK_GEOMETRY_INLINE SignedDistancePair closest_points_capsule_capsule(
    const CapsuleSegment& a, const CapsuleSegment& b,
    const Eigen::Vector3d& nhat_hint_W = Eigen::Vector3d::Zero()) noexcept {
  return closest_points_capsule_capsule(prepare_segment(a.p0.data(), a.p1.data()), a.radius,
                                        prepare_segment(b.p0.data(), b.p1.data()), b.radius, nhat_hint_W);
}

// Batched: out[i] = closest_points_capsule_capsule(a[i], b[i], hints[i]), bit for bit; four pairs
// at a time across SIMD lanes as described in capsule_batch.hpp.
// Preconditions: a, b, out have the same size; hints is empty (no hints) or of that size.
void closest_points_capsule_capsule_batch(std::span<const CapsuleSegment> a,
                                          std::span<const CapsuleSegment> b,
                                          std::span<SignedDistancePair> out,
                                          std::span<const Eigen::Vector3d> hints = {}) noexcept;

// Index pair into a capsule array (e.g. one row of a collision matrix).
struct CapsulePairIndex {
  std::uint32_t a = 0;
  std::uint32_t b = 0;
};

// Batched over a capsule array: out[k] = closest_points_capsule_capsule(capsules[pairs[k].a],
// capsules[pairs[k].b], hints[k]). Preconditions: indices < capsules.size(), out.size() ==
// pairs.size(), hints empty or of pairs.size().
void closest_points_capsule_pairs(std::span<const CapsuleSegment> capsules,
                                  std::span<const CapsulePairIndex> pairs,
                                  std::span<SignedDistancePair> out,
                                  std::span<const Eigen::Vector3d> hints = {}) noexcept;

}  // namespace capstack::geometry
