#include "capstack/geometry/capsule_batch.hpp"

#include <cmath>
#include <cstring>

namespace capstack::geometry {
namespace {

void scalarPair(std::span<const PreparedSegment> segments, std::span<const double> radii, const PreparedPairRef& p) noexcept {
  const Eigen::Vector3d hint = p.hint != nullptr ? *p.hint : Eigen::Vector3d::Zero();
  *p.out = closest_points_capsule_capsule(segments[p.a], radii[p.a], segments[p.b], radii[p.b], hint);
}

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

inline v4d load(const double* p) noexcept {
  v4d v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// Lanes [0, count) of `block` in general position; the others are flagged for the scalar kernel.
// Inputs are gathered into plain arrays and loaded whole (inserting lanes one by one would go
// through memory for every element); results are stored whole and scattered from arrays.
__attribute__((always_inline)) inline void vectorBlock(std::span<const PreparedSegment> segments, std::span<const double> radii,
                                                      const PreparedPairRef* block, int count) noexcept {
  enum { PAx, PAy, PAz, DAx, DAy, DAz, PBx, PBy, PBz, DBx, DBy, DBz, AA, CC, IA, IC, RA, RB, kIn };
  alignas(32) double in[kIn][kLanes];
  for (int l = 0; l < kLanes; ++l) {
    const PreparedPairRef& p = block[l < count ? l : count - 1];
    const PreparedSegment& A = segments[p.a];
    const PreparedSegment& B = segments[p.b];
    for (int i = 0; i < 3; ++i) {
      in[PAx + i][l] = A.p[i];
      in[DAx + i][l] = A.d[i];
      in[PBx + i][l] = B.p[i];
      in[DBx + i][l] = B.d[i];
    }
    in[AA][l] = A.dd, in[CC][l] = B.dd, in[IA][l] = A.inv_dd, in[IC][l] = B.inv_dd;
    in[RA][l] = radii[p.a], in[RB][l] = radii[p.b];
  }
  const V3 pA{load(in[PAx]), load(in[PAy]), load(in[PAz])};
  const V3 dA{load(in[DAx]), load(in[DAy]), load(in[DAz])};
  const V3 pB{load(in[PBx]), load(in[PBy]), load(in[PBz])};
  const V3 dB{load(in[DBx]), load(in[DBy]), load(in[DBz])};
  const v4d a = load(in[AA]), c = load(in[CC]), inv_a = load(in[IA]), inv_c = load(in[IC]);
  const v4d rA = load(in[RA]), rB = load(in[RB]);
  // The general branch of closest_points_segment_segment(), formula by formula.
  const V3 r{pA.x - pB.x, pA.y - pB.y, pA.z - pB.z};
  const v4d d = dot(dA, r);
  const v4d e = dot(dB, r);
  const v4d b = dot(dA, dB);
  const V3 n = cross(dA, dB);
  const v4d nn = dot(n, n);
  const v4d ac = a * c;
  const V3 w = cross(dB, r);
  const v4d s0 = clamp01(dot(w, n) / nn);
  const v4d t = clamp01((e + b * s0) * inv_c);
  const v4d s = clamp01((b * t - d) * inv_a);
  const V3 v{r.x + s * dA.x - t * dB.x, r.y + s * dA.y - t * dB.y, r.z + s * dA.z - t * dB.z};
  alignas(32) double vv[kLanes];
  const v4d vv4 = dot(v, v);
  std::memcpy(vv, &vv4, sizeof vv);
  for (double& x : vv) x = std::sqrt(x);
  const v4d dist = load(vv);
  // finish_capsule_pair(): the normal along the connecting vector when it is long enough.
  const v4d scale2 = dot(r, r) + a + c;
  const v4d inv = 1.0 / dist;
  const V3 nh{v.x * inv, v.y * inv, v.z * inv};
  const V3 cA{pA.x + s * dA.x, pA.y + s * dA.y, pA.z + s * dA.z};
  const V3 cB{pB.x + t * dB.x, pB.y + t * dB.y, pB.z + t * dB.z};
  enum { NX, NY, NZ, WAx, WAy, WAz, WBx, WBy, WBz, DIST, SS, TT, kOut };
  alignas(32) double out[kOut][kLanes];
  const v4d results[kOut] = {nh.x, nh.y, nh.z, cA.x - rA * nh.x, cA.y - rA * nh.y, cA.z - rA * nh.z,
                             cB.x + rB * nh.x, cB.y + rB * nh.y, cB.z + rB * nh.z, dist - rA - rB, s, t};
  std::memcpy(out, results, sizeof out);
  const auto mask = (a > detail::kMinSquaredLength) & (c > detail::kMinSquaredLength) &
                    (nn > detail::kAccurateCrossSine2 * ac) &
                    (dist * dist > kNormalTolerance * kNormalTolerance * scale2);
  for (int l = 0; l < count; ++l) {
    const PreparedPairRef& p = block[l];
    if (mask[l] == 0) {
      scalarPair(segments, radii, p);
      continue;
    }
    SignedDistancePair& o = *p.out;
    o.nhat_BA_W = {out[NX][l], out[NY][l], out[NZ][l]};
    o.p_WA = {out[WAx][l], out[WAy][l], out[WAz][l]};
    o.p_WB = {out[WBx][l], out[WBy][l], out[WBz][l]};
    o.distance = out[DIST][l];
    o.s = out[SS][l];
    o.t = out[TT][l];
    o.normal_well_defined = true;
  }
}

// Compiled twice, and picked at load time: with AVX2 (four lanes in one register) where the CPU
// has it, SSE2 otherwise. No FMA: results stay those of the scalar kernel.
__attribute__((target_clones("avx2", "default"))) void vectorPairs(std::span<const PreparedSegment> segments,
                                                                   std::span<const double> radii,
                                                                   std::span<const PreparedPairRef> pairs) noexcept {
  const std::size_t n = pairs.size();
  for (std::size_t k = 0; k < n; k += kLanes) {
    const int count = static_cast<int>(n - k < kLanes ? n - k : kLanes);
    vectorBlock(segments, radii, pairs.data() + k, count);
  }
}

#endif

}  // namespace

void closest_points_prepared_capsule_pairs(std::span<const PreparedSegment> segments, std::span<const double> radii,
                                           std::span<const PreparedPairRef> pairs) noexcept {
#if defined(__GNUC__)
  vectorPairs(segments, radii, pairs);
#else
  for (const PreparedPairRef& p : pairs) scalarPair(segments, radii, p);
#endif
}

}  // namespace capstack::geometry
