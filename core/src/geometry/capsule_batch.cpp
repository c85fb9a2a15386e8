#include "capstack/geometry/capsule_batch.hpp"

#include <cassert>
#include <cmath>
#include <cstring>

namespace capstack::geometry {
namespace {

const Eigen::Vector3d kNoHint = Eigen::Vector3d::Zero();

#if defined(__GNUC__)

// Four lanes are two SSE2 registers without AVX. GCC notes that passing such vectors by value
// would have a different ABI with AVX: irrelevant here, every function taking them is internal.
// (Clang knows this pragma and the warning too.)
#pragma GCC diagnostic ignored "-Wpsabi"

constexpr int kLanes = 4;
using v4d = double __attribute__((vector_size(8 * kLanes)));

inline v4d clamp01(v4d x) noexcept {
  const v4d zero = {0.0, 0.0, 0.0, 0.0};
  const v4d one = {1.0, 1.0, 1.0, 1.0};
  x = x > zero ? x : zero;  // NaN -> 0, as the scalar clamp
  return x < one ? x : one;
}

struct V3 {
  v4d x, y, z;
};

inline v4d dot(const V3& a, const V3& b) noexcept { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(const V3& a, const V3& b) noexcept {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline V3 sub(const V3& a, const V3& b) noexcept { return {a.x - b.x, a.y - b.y, a.z - b.z}; }

// One value per lane, read straight into a register (no round trip through memory).
template <class F>
__attribute__((always_inline)) inline v4d gather(const F& f) noexcept {
  return v4d{f(0), f(1), f(2), f(3)};
}

// Four pairs side by side, as prepare_segment() would have them.
struct Lanes {
  V3 pA, dA, pB, dB;
  v4d a, c, inv_a, inv_c, rA, rB;
};

__attribute__((always_inline)) inline Lanes fromPrepared(const PreparedSegment* const* A, const PreparedSegment* const* B,
                                                        const double* rA, const double* rB) noexcept {
  Lanes in;
  in.pA = {gather([&](int l) { return A[l]->p[0]; }), gather([&](int l) { return A[l]->p[1]; }),
           gather([&](int l) { return A[l]->p[2]; })};
  in.dA = {gather([&](int l) { return A[l]->d[0]; }), gather([&](int l) { return A[l]->d[1]; }),
           gather([&](int l) { return A[l]->d[2]; })};
  in.pB = {gather([&](int l) { return B[l]->p[0]; }), gather([&](int l) { return B[l]->p[1]; }),
           gather([&](int l) { return B[l]->p[2]; })};
  in.dB = {gather([&](int l) { return B[l]->d[0]; }), gather([&](int l) { return B[l]->d[1]; }),
           gather([&](int l) { return B[l]->d[2]; })};
  in.a = gather([&](int l) { return A[l]->dd; });
  in.c = gather([&](int l) { return B[l]->dd; });
  in.inv_a = gather([&](int l) { return A[l]->inv_dd; });
  in.inv_c = gather([&](int l) { return B[l]->inv_dd; });
  in.rA = gather([&](int l) { return rA[l]; });
  in.rB = gather([&](int l) { return rB[l]; });
  return in;
}

// prepare_segment() across lanes: the same operations, so the same bits.
__attribute__((always_inline)) inline v4d inverseOrZero(v4d dd) noexcept {
  const v4d min = {detail::kMinSquaredLength, detail::kMinSquaredLength, detail::kMinSquaredLength,
                   detail::kMinSquaredLength};
  const v4d zero = {0.0, 0.0, 0.0, 0.0};
  return dd > min ? 1.0 / dd : zero;
}

__attribute__((always_inline)) inline Lanes fromCapsules(const CapsuleSegment* const* A, const CapsuleSegment* const* B) noexcept {
  Lanes in;
  in.pA = {gather([&](int l) { return A[l]->p0.x(); }), gather([&](int l) { return A[l]->p0.y(); }),
           gather([&](int l) { return A[l]->p0.z(); })};
  const V3 qA{gather([&](int l) { return A[l]->p1.x(); }), gather([&](int l) { return A[l]->p1.y(); }),
              gather([&](int l) { return A[l]->p1.z(); })};
  in.pB = {gather([&](int l) { return B[l]->p0.x(); }), gather([&](int l) { return B[l]->p0.y(); }),
           gather([&](int l) { return B[l]->p0.z(); })};
  const V3 qB{gather([&](int l) { return B[l]->p1.x(); }), gather([&](int l) { return B[l]->p1.y(); }),
              gather([&](int l) { return B[l]->p1.z(); })};
  in.dA = sub(qA, in.pA);
  in.dB = sub(qB, in.pB);
  in.a = dot(in.dA, in.dA);
  in.c = dot(in.dB, in.dB);
  in.inv_a = inverseOrZero(in.a);
  in.inv_c = inverseOrZero(in.c);
  in.rA = gather([&](int l) { return A[l]->radius; });
  in.rB = gather([&](int l) { return B[l]->radius; });
  return in;
}

enum { NX, NY, NZ, WAx, WAy, WAz, WBx, WBy, WBz, DIST, SS, TT, kOut };
struct LaneResults {
  alignas(32) double v[kOut][kLanes];
  alignas(32) long long general[kLanes];  // nonzero: the lane is in general position, v holds its result
};

// The general branch of closest_points_segment_segment() and finish_capsule_pair(), formula by
// formula (no FMA in either target: the same roundings as the scalar kernel).
__attribute__((always_inline)) inline void solve(const Lanes& in, LaneResults& res) noexcept {
  const V3 r = sub(in.pA, in.pB);
  const v4d d = dot(in.dA, r);
  const v4d e = dot(in.dB, r);
  const v4d b = dot(in.dA, in.dB);
  const V3 n = cross(in.dA, in.dB);
  const v4d nn = dot(n, n);
  const V3 w = cross(in.dB, r);
  const v4d s0 = clamp01(dot(w, n) / nn);
  const v4d t = clamp01((e + b * s0) * in.inv_c);
  const v4d s = clamp01((b * t - d) * in.inv_a);
  const V3 v{r.x + s * in.dA.x - t * in.dB.x, r.y + s * in.dA.y - t * in.dB.y, r.z + s * in.dA.z - t * in.dB.z};
  const v4d vv = dot(v, v);
  // The file is compiled without errno for math (CMakeLists): these become one vector sqrt.
  v4d dist;
  for (int l = 0; l < kLanes; ++l) dist[l] = std::sqrt(vv[l]);
  const v4d scale2 = dot(r, r) + in.a + in.c;
  const v4d inv = 1.0 / dist;
  const V3 nh{v.x * inv, v.y * inv, v.z * inv};
  const v4d results[kOut] = {nh.x,
                             nh.y,
                             nh.z,
                             (in.pA.x + s * in.dA.x) - in.rA * nh.x,
                             (in.pA.y + s * in.dA.y) - in.rA * nh.y,
                             (in.pA.z + s * in.dA.z) - in.rA * nh.z,
                             (in.pB.x + t * in.dB.x) + in.rB * nh.x,
                             (in.pB.y + t * in.dB.y) + in.rB * nh.y,
                             (in.pB.z + t * in.dB.z) + in.rB * nh.z,
                             dist - in.rA - in.rB,
                             s,
                             t};
  std::memcpy(res.v, results, sizeof res.v);
  const auto general = (in.a > detail::kMinSquaredLength) & (in.c > detail::kMinSquaredLength) &
                       (nn > detail::kAccurateCrossSine2 * (in.a * in.c)) &
                       (dist * dist > kNormalTolerance * kNormalTolerance * scale2);
  std::memcpy(res.general, &general, sizeof res.general);
}

__attribute__((always_inline)) inline void write(const LaneResults& res, int l, SignedDistancePair& o) noexcept {
  o.nhat_BA_W = {res.v[NX][l], res.v[NY][l], res.v[NZ][l]};
  o.p_WA = {res.v[WAx][l], res.v[WAy][l], res.v[WAz][l]};
  o.p_WB = {res.v[WBx][l], res.v[WBy][l], res.v[WBz][l]};
  o.distance = res.v[DIST][l];
  o.s = res.v[SS][l];
  o.t = res.v[TT][l];
  o.normal_well_defined = true;
}

// Each layout is compiled twice and picked at load time: with AVX2 (four lanes in one register)
// where the CPU has it, SSE2 otherwise. No FMA in either: results stay those of the scalar kernel.
// A tail of fewer than four pairs repeats its last pair in the unused lanes.

__attribute__((target_clones("avx2", "default"))) void preparedPairs(std::span<const PreparedSegment> segments,
                                                                     std::span<const double> radii,
                                                                     std::span<const PreparedPairRef> pairs) noexcept {
  const std::size_t n = pairs.size();
  for (std::size_t k = 0; k < n; k += kLanes) {
    const int count = static_cast<int>(n - k < kLanes ? n - k : kLanes);
    const PreparedPairRef* block = pairs.data() + k;
    const PreparedSegment* A[kLanes];
    const PreparedSegment* B[kLanes];
    double rA[kLanes], rB[kLanes];
    for (int l = 0; l < kLanes; ++l) {
      const PreparedPairRef& p = block[l < count ? l : count - 1];
      A[l] = &segments[p.a], B[l] = &segments[p.b];
      rA[l] = radii[p.a], rB[l] = radii[p.b];
    }
    LaneResults res;
    solve(fromPrepared(A, B, rA, rB), res);
    for (int l = 0; l < count; ++l) {
      const PreparedPairRef& p = block[l];
      if (res.general[l] != 0) {
        write(res, l, *p.out);
      } else {
        const Eigen::Vector3d hint = p.hint != nullptr ? *p.hint : kNoHint;
        *p.out = closest_points_capsule_capsule(*A[l], rA[l], *B[l], rB[l], hint);
      }
    }
  }
}

__attribute__((target_clones("avx2", "default"))) void capsulePairs(const CapsuleSegment* a, const CapsuleSegment* b,
                                                                    std::size_t a_stride, std::size_t b_stride,
                                                                    const CapsulePairIndex* index, std::size_t n,
                                                                    SignedDistancePair* out,
                                                                    const Eigen::Vector3d* hints) noexcept {
  for (std::size_t k = 0; k < n; k += kLanes) {
    const int count = static_cast<int>(n - k < kLanes ? n - k : kLanes);
    const CapsuleSegment* A[kLanes];
    const CapsuleSegment* B[kLanes];
    for (int l = 0; l < kLanes; ++l) {
      const std::size_t i = k + static_cast<std::size_t>(l < count ? l : count - 1);
      A[l] = index != nullptr ? a + index[i].a : a + i * a_stride;
      B[l] = index != nullptr ? b + index[i].b : b + i * b_stride;
    }
    LaneResults res;
    solve(fromCapsules(A, B), res);
    for (int l = 0; l < count; ++l) {
      const std::size_t i = k + static_cast<std::size_t>(l);
      if (res.general[l] != 0) {
        write(res, l, out[i]);
      } else {
        out[i] = closest_points_capsule_capsule(*A[l], *B[l], hints != nullptr ? hints[i] : kNoHint);
      }
    }
  }
}

#endif

}  // namespace

void closest_points_prepared_capsule_pairs(std::span<const PreparedSegment> segments, std::span<const double> radii,
                                           std::span<const PreparedPairRef> pairs) noexcept {
#if defined(__GNUC__)
  preparedPairs(segments, radii, pairs);
#else
  for (const PreparedPairRef& p : pairs)
    *p.out = closest_points_capsule_capsule(segments[p.a], radii[p.a], segments[p.b], radii[p.b],
                                            p.hint != nullptr ? *p.hint : kNoHint);
#endif
}

void closest_points_capsule_capsule_batch(std::span<const CapsuleSegment> a, std::span<const CapsuleSegment> b,
                                          std::span<SignedDistancePair> out,
                                          std::span<const Eigen::Vector3d> hints) noexcept {
  assert(a.size() == b.size() && a.size() == out.size());
  assert(hints.empty() || hints.size() == a.size());
#if defined(__GNUC__)
  capsulePairs(a.data(), b.data(), 1, 1, nullptr, out.size(), out.data(), hints.empty() ? nullptr : hints.data());
#else
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = closest_points_capsule_capsule(a[i], b[i], hints.empty() ? kNoHint : hints[i]);
#endif
}

void closest_points_capsule_pairs(std::span<const CapsuleSegment> capsules, std::span<const CapsulePairIndex> pairs,
                                  std::span<SignedDistancePair> out, std::span<const Eigen::Vector3d> hints) noexcept {
  assert(out.size() == pairs.size());
  assert(hints.empty() || hints.size() == pairs.size());
#if defined(__GNUC__)
  capsulePairs(capsules.data(), capsules.data(), 0, 0, pairs.data(), out.size(), out.data(),
               hints.empty() ? nullptr : hints.data());
#else
  for (std::size_t k = 0; k < out.size(); ++k)
    out[k] = closest_points_capsule_capsule(capsules[pairs[k].a], capsules[pairs[k].b],
                                            hints.empty() ? kNoHint : hints[k]);
#endif
}

}  // namespace capstack::geometry
