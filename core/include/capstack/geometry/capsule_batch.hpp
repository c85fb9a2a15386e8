#pragma once
// Closest points of many capsule pairs at once: the batched path of a collision matrix.
//
// Pairs are processed four at a time across SIMD lanes (GCC/Clang vector extensions; SSE2 on
// any x86-64, wider where the target has it), in the general position of
// closest_points_segment_segment(): the same formulas in the same order, so results agree with
// the scalar kernel to rounding. Lanes outside the general position — a zero-length segment,
// segments within ~0.6 degrees of parallel (which need the error-free cross product), touching
// centre lines (normal from the fallback rule) — are recomputed by the scalar kernel, so the
// batch is exactly as robust as closest_points_capsule_capsule(). No allocation, no exceptions.

#include "capstack/geometry/capsule_distance.hpp"
#include "capstack/geometry/segment_distance.hpp"

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <span>

namespace capstack::geometry {

// One pair of a batch: indices into the segment/radius arrays, where to write the result, and
// an optional normal hint (nullptr = none; may point into *out, it is read before writing).
struct PreparedPairRef {
  std::uint32_t a = 0;
  std::uint32_t b = 0;
  SignedDistancePair* out = nullptr;
  const Eigen::Vector3d* hint = nullptr;
};

// out = closest_points_capsule_capsule(segments[a], radii[a], segments[b], radii[b], hint) for
// every pair. Preconditions: indices in range, finite coordinates, radii >= 0, out != nullptr.
void closest_points_prepared_capsule_pairs(std::span<const PreparedSegment> segments, std::span<const double> radii,
                                           std::span<const PreparedPairRef> pairs) noexcept;

}  // namespace capstack::geometry
