// Capsule-capsule signed distance: conventions (signs, witness points, normal direction),
// penetration, degenerate normals and hints, d_dot = n . (v_A - v_B), batch variants.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "capstack/geometry/capsule_batch.hpp"
#include "capstack/geometry/capsule_distance.hpp"
#include "exact_distance.hpp"

namespace cg = capstack::geometry;
using V3 = Eigen::Vector3d;

namespace {


// Distance from p to segment [a, b] in long double.
double point_segment(const V3& p, const V3& a, const V3& b) { return capstack::test::pointSegment(p, a, b); }

double segment_distance_ref(const cg::CapsuleSegment& A, const cg::CapsuleSegment& B) {
  return capstack::test::segmentSegment(A.p0, A.p1, B.p0, B.p1);
}

V3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return V3(n(rng), n(rng), n(rng)).normalized();
}

cg::CapsuleSegment random_capsule(std::mt19937_64& rng, double box = 1.0) {
  std::uniform_real_distribution<double> u(0.0, box);
  std::uniform_real_distribution<double> len(0.0, 0.5);
  std::uniform_real_distribution<double> rad(0.0, 0.2);
  const V3 c(u(rng), u(rng), u(rng));
  const V3 half = 0.5 * len(rng) * random_unit(rng);
  return {c - half, c + half, rad(rng)};
}

void expect_conventions(const cg::CapsuleSegment& A, const cg::CapsuleSegment& B,
                        const cg::SignedDistancePair& r, double tol) {
  EXPECT_NEAR(r.nhat_BA_W.norm(), 1.0, 1e-15);
  // Witness points on the surfaces (distance to own centre segment = own radius).
  EXPECT_NEAR(point_segment(r.p_WA, A.p0, A.p1), A.radius, tol);
  EXPECT_NEAR(point_segment(r.p_WB, B.p0, B.p1), B.radius, tol);
  // p_WA - p_WB = d n, in penetration too.
  EXPECT_LE((r.p_WA - r.p_WB - r.distance * r.nhat_BA_W).norm(), tol);
  // Normal points from B's centre-segment point to A's.
  const V3 cA = A.p0 + r.s * (A.p1 - A.p0), cB = B.p0 + r.t * (B.p1 - B.p0);
  if (r.normal_well_defined) {
    EXPECT_GT(r.nhat_BA_W.dot(cA - cB), 0.0);
  }
}

}  // namespace

TEST(CapsuleDistance, RandomPairsSignedDistanceAndWitnesses) {
  std::mt19937_64 rng(42);
  int penetrating = 0;
  for (int i = 0; i < 20000; ++i) {
    const cg::CapsuleSegment A = random_capsule(rng), B = random_capsule(rng);
    const auto r = cg::closest_points_capsule_capsule(A, B);
    const double ref = segment_distance_ref(A, B) - A.radius - B.radius;
    EXPECT_NEAR(r.distance, ref, 2e-15) << i;
    expect_conventions(A, B, r, 2e-15);
    EXPECT_TRUE(r.normal_well_defined);
    penetrating += r.distance < 0;
  }
  EXPECT_GT(penetrating, 1000);  // the sample covers penetration as well
}

TEST(CapsuleDistance, SwappingArgumentsFlipsNormal) {
  std::mt19937_64 rng(1);
  for (int i = 0; i < 1000; ++i) {
    const cg::CapsuleSegment A = random_capsule(rng), B = random_capsule(rng);
    const auto ab = cg::closest_points_capsule_capsule(A, B);
    const auto ba = cg::closest_points_capsule_capsule(B, A);
    EXPECT_NEAR(ab.distance, ba.distance, 1e-15);
    EXPECT_LE((ab.nhat_BA_W + ba.nhat_BA_W).norm(), 1e-12);
  }
}

TEST(CapsuleDistance, DistanceRateEqualsNormalDotRelativeVelocity) {
  // d_dot = nhat_BA . (v_A - v_B), v_X = velocity of the witness point under a rigid motion.
  std::mt19937_64 rng(8);
  std::normal_distribution<double> n(0.0, 1.0);
  int checked = 0;
  for (int i = 0; i < 500; ++i) {
    const cg::CapsuleSegment A = random_capsule(rng), B = random_capsule(rng);
    const V3 vA(n(rng), n(rng), n(rng)), wA(n(rng), n(rng), n(rng));
    const V3 vB(n(rng), n(rng), n(rng)), wB(n(rng), n(rng), n(rng));
    const V3 oA = 0.5 * (A.p0 + A.p1), oB = 0.5 * (B.p0 + B.p1);
    auto moved = [](const cg::CapsuleSegment& c, const V3& o, const V3& v, const V3& w, double h) {
      const Eigen::Matrix3d R = Eigen::AngleAxisd(w.norm() * h, w.normalized()).toRotationMatrix();
      return cg::CapsuleSegment{o + h * v + R * (c.p0 - o), o + h * v + R * (c.p1 - o), c.radius};
    };
    const auto r = cg::closest_points_capsule_capsule(A, B);
    const auto s = cg::closest_points_segment_segment(A.p0.data(), A.p1.data(), B.p0.data(),
                                                      B.p1.data());
    // Skip ties of the closest-point pair (parallel) and non-smooth points (s or t at a kink).
    if (s.parallel) continue;
    const double h = 1e-6;
    const double dp = cg::closest_points_capsule_capsule(moved(A, oA, vA, wA, h),
                                                         moved(B, oB, vB, wB, h)).distance;
    const double dm = cg::closest_points_capsule_capsule(moved(A, oA, vA, wA, -h),
                                                         moved(B, oB, vB, wB, -h)).distance;
    const V3 vpA = vA + wA.cross(r.p_WA - oA), vpB = vB + wB.cross(r.p_WB - oB);
    EXPECT_NEAR((dp - dm) / (2 * h), r.nhat_BA_W.dot(vpA - vpB), 1e-4) << i;
    ++checked;
  }
  EXPECT_GT(checked, 450);
}

TEST(CapsuleDistance, NormalKeepsDirectionThroughPenetration) {
  // A crosses above B (perpendicular) and moves down through it. With the previous normal as
  // hint, the normal stays +z through contact, penetration and centre-line crossing.
  const cg::CapsuleSegment B{V3(-1, 0, 0), V3(1, 0, 0), 0.1};
  V3 hint = V3::Zero();
  double prev_d = 1e9;
  for (int i = 0; i <= 400; ++i) {
    const double z = 0.5 - 1.0 * i / 400.0;  // through z = 0 (crossing) down to -0.5
    const cg::CapsuleSegment A{V3(0.2, -1, z), V3(0.2, 1, z), 0.05};
    const auto r = cg::closest_points_capsule_capsule(A, B, hint);
    EXPECT_NEAR(r.distance, std::abs(z) - 0.15, 1e-15) << z;
    if (z > 0) {
      EXPECT_TRUE(r.normal_well_defined);
      EXPECT_LE((r.nhat_BA_W - V3::UnitZ()).norm(), 1e-15) << z;
      EXPECT_LT(r.distance, prev_d);
    } else if (z == 0.0) {
      EXPECT_FALSE(r.normal_well_defined);
      EXPECT_LE((r.nhat_BA_W - V3::UnitZ()).norm(), 1e-15);  // cross(dA, dB) = -z, hint flips
    } else {
      EXPECT_LE((r.nhat_BA_W + V3::UnitZ()).norm(), 1e-15) << z;  // geometry says -z now
    }
    expect_conventions(A, B, r, 1e-15);
    hint = r.nhat_BA_W;
    prev_d = r.distance;
  }
}

TEST(CapsuleDistance, CrossingCentreLinesUsePerpendicularAndHint) {
  const cg::CapsuleSegment A{V3(-1, 0, 0), V3(1, 0, 0), 0.1};
  const cg::CapsuleSegment B{V3(0, -1, 0), V3(0, 1, 0), 0.2};
  const auto r = cg::closest_points_capsule_capsule(A, B);
  EXPECT_FALSE(r.normal_well_defined);
  EXPECT_EQ(r.nhat_BA_W, V3::UnitZ());  // normalize(dA x dB) = +z
  EXPECT_DOUBLE_EQ(r.distance, -0.3);
  expect_conventions(A, B, r, 1e-15);
  const auto flipped = cg::closest_points_capsule_capsule(A, B, V3(0.1, 0.3, -1));
  EXPECT_EQ(flipped.nhat_BA_W, -V3::UnitZ());
  EXPECT_EQ(flipped.p_WA, V3(0, 0, 0.1));
  EXPECT_EQ(flipped.p_WB, V3(0, 0, -0.2));
}

TEST(CapsuleDistance, CollinearAndCoincidentDegenerateNormals) {
  // Collinear overlapping segments: normal perpendicular to the axis, hint respected.
  const cg::CapsuleSegment A{V3(0, 0, 0), V3(1, 0, 0), 0.1};
  const cg::CapsuleSegment B{V3(0.5, 0, 0), V3(2, 0, 0), 0.1};
  const auto r = cg::closest_points_capsule_capsule(A, B);
  EXPECT_FALSE(r.normal_well_defined);
  EXPECT_NEAR(r.nhat_BA_W.dot(V3::UnitX()), 0.0, 1e-15);
  EXPECT_NEAR(r.nhat_BA_W.norm(), 1.0, 1e-15);
  const auto h = cg::closest_points_capsule_capsule(A, B, V3(0.3, 0, 2));
  EXPECT_LE((h.nhat_BA_W - V3::UnitZ()).norm(), 1e-15);
  // Coincident spheres: hint, else +z.
  const cg::CapsuleSegment S{V3(1, 2, 3), V3(1, 2, 3), 0.1};
  const auto ss = cg::closest_points_capsule_capsule(S, S);
  EXPECT_FALSE(ss.normal_well_defined);
  EXPECT_EQ(ss.nhat_BA_W, V3::UnitZ());
  EXPECT_DOUBLE_EQ(ss.distance, -0.2);
  const auto sh = cg::closest_points_capsule_capsule(S, S, V3(0, -2, 0));
  EXPECT_EQ(sh.nhat_BA_W, -V3::UnitY());
  // Sphere centre on a segment.
  const cg::CapsuleSegment P{V3(0.25, 0, 0), V3(0.25, 0, 0), 0.05};
  const auto ps = cg::closest_points_capsule_capsule(P, A, V3(0, 1, 0));
  EXPECT_FALSE(ps.normal_well_defined);
  EXPECT_LE((ps.nhat_BA_W - V3::UnitY()).norm(), 1e-15);
  EXPECT_DOUBLE_EQ(ps.t, 0.25);
}

TEST(CapsuleDistance, SpheresAndParallelCapsules) {
  const cg::CapsuleSegment S1{V3(0, 0, 0), V3(0, 0, 0), 0.5};
  const cg::CapsuleSegment S2{V3(3, 4, 0), V3(3, 4, 0), 1.0};
  const auto r = cg::closest_points_capsule_capsule(S1, S2);
  EXPECT_DOUBLE_EQ(r.distance, 3.5);
  EXPECT_LE((r.nhat_BA_W - V3(-0.6, -0.8, 0)).norm(), 1e-15);
  EXPECT_LE((r.p_WA - V3(0.3, 0.4, 0)).norm(), 1e-15);
  EXPECT_LE((r.p_WB - V3(2.4, 3.2, 0)).norm(), 1e-15);
  // Parallel overlapping capsules: witness points in the middle of the overlap.
  const cg::CapsuleSegment A{V3(0, 0, 0), V3(2, 0, 0), 0.1};
  const cg::CapsuleSegment B{V3(3, 0, 1), V3(1, 0, 1), 0.2};
  const auto p = cg::closest_points_capsule_capsule(A, B);
  EXPECT_DOUBLE_EQ(p.distance, 0.7);
  EXPECT_LE((p.p_WA - V3(1.5, 0, 0.1)).norm(), 1e-15);
  EXPECT_LE((p.p_WB - V3(1.5, 0, 0.8)).norm(), 1e-15);
  EXPECT_LE((p.nhat_BA_W + V3::UnitZ()).norm(), 1e-15);
}

TEST(CapsuleDistance, FarFromOriginRelativeAccuracy) {
  std::mt19937_64 rng(77);
  const V3 offset(987.654, -765.4321, 999.9);
  double worst = 0;
  for (int i = 0; i < 5000; ++i) {
    cg::CapsuleSegment A = random_capsule(rng), B = random_capsule(rng);
    A.p0 += offset, A.p1 += offset, B.p0 += offset, B.p1 += offset;
    const auto r = cg::closest_points_capsule_capsule(A, B);
    const double ref = segment_distance_ref(A, B) - A.radius - B.radius;
    worst = std::max(worst, std::abs(r.distance - ref));
    // Witness points carry the representation error of coordinates ~1e3 (ulp = 1.1e-13).
    expect_conventions(A, B, r, 1e-12);
  }
  EXPECT_LE(worst, 4e-15);
  std::printf("capsules at 1e3 m: max distance error %.3g m\n", worst);
}

TEST(CapsuleDistance, BatchVariantsMatchSingleCalls) {
  std::mt19937_64 rng(5);
  std::vector<cg::CapsuleSegment> a, b, all;
  std::vector<V3> hints;
  for (int i = 0; i < 500; ++i) {
    a.push_back(random_capsule(rng));
    b.push_back(random_capsule(rng));
    hints.push_back(random_unit(rng));
  }
  b[7] = {V3(a[7].p0.x(), -1, 0), V3(a[7].p0.x(), 1, 0), 0.1};  // crossing: hint matters
  a[7].p0.y() = a[7].p1.y() = 0, a[7].p0.z() = a[7].p1.z() = 0;
  std::vector<cg::SignedDistancePair> out(a.size());
  cg::closest_points_capsule_capsule_batch(a, b, out, hints);
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto r = cg::closest_points_capsule_capsule(a[i], b[i], hints[i]);
    EXPECT_EQ(out[i].distance, r.distance);
    EXPECT_EQ(out[i].p_WA, r.p_WA);
    EXPECT_EQ(out[i].p_WB, r.p_WB);
    EXPECT_EQ(out[i].nhat_BA_W, r.nhat_BA_W);
  }
  EXPECT_GT(out[7].nhat_BA_W.dot(hints[7]), 0.0);
  cg::closest_points_capsule_capsule_batch(a, b, out);  // no hints
  EXPECT_EQ(out[3].distance, cg::closest_points_capsule_capsule(a[3], b[3]).distance);

  all = a;
  all.insert(all.end(), b.begin(), b.end());
  std::vector<cg::CapsulePairIndex> pairs;
  for (std::uint32_t i = 0; i < 20; ++i) pairs.push_back({i, 999 - i});
  std::vector<cg::SignedDistancePair> pout(pairs.size());
  cg::closest_points_capsule_pairs(all, pairs, pout);
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    EXPECT_EQ(pout[k].distance,
              cg::closest_points_capsule_capsule(all[pairs[k].a], all[pairs[k].b]).distance);
  }
}

// The SIMD batch reproduces the scalar kernel: the same formulas in the same order in general
// position, and the scalar kernel itself for points, near-parallel pairs and touching centre
// lines (mixed into every block of four here, so each lane position meets them).
TEST(CapsuleDistance, PreparedPairBatchMatchesScalarKernel) {
  std::mt19937_64 rng(11);
  std::vector<cg::PreparedSegment> segs;
  std::vector<double> radii;
  auto add = [&](const V3& p, const V3& q, double r) {
    segs.push_back(cg::prepare_segment(p.data(), q.data()));
    radii.push_back(r);
    return static_cast<std::uint32_t>(segs.size() - 1);
  };
  std::vector<std::pair<std::uint32_t, std::uint32_t>> idx;
  for (int i = 0; i < 2000; ++i) {
    const auto A = random_capsule(rng), B = random_capsule(rng);
    const std::uint32_t a = add(A.p0, A.p1, A.radius);
    switch (i % 7) {
      case 1: idx.emplace_back(a, add(B.p0, B.p0, B.radius)); break;              // B is a point
      case 3: idx.emplace_back(a, add(A.p0 + V3(0, 0, 0.3), A.p1 + V3(0, 0, 0.3) + 1e-5 * random_unit(rng), B.radius)); break;  // nearly parallel
      case 5: idx.emplace_back(a, add(0.5 * (A.p0 + A.p1) - 0.2 * random_unit(rng).cross(A.p1 - A.p0), 0.5 * (A.p0 + A.p1), B.radius)); break;  // touching centre lines
      default: idx.emplace_back(a, add(B.p0, B.p1, B.radius)); break;
    }
  }
  std::vector<cg::SignedDistancePair> out(idx.size());
  std::vector<V3> hints(idx.size());
  std::vector<cg::PreparedPairRef> refs;
  for (std::size_t k = 0; k < idx.size(); ++k) {
    hints[k] = random_unit(rng);
    refs.push_back({idx[k].first, idx[k].second, &out[k], k % 2 == 0 ? &hints[k] : nullptr});
  }
  refs.pop_back();  // a last block of three lanes
  cg::closest_points_prepared_capsule_pairs(segs, radii, refs);
  int general = 0;
  for (std::size_t k = 0; k < refs.size(); ++k) {
    const auto& A = segs[idx[k].first];
    const auto& B = segs[idx[k].second];
    const auto r = cg::closest_points_capsule_capsule(A, radii[idx[k].first], B, radii[idx[k].second],
                                                      k % 2 == 0 ? hints[k] : V3::Zero());
    const double tol = 1e-15 * (1.0 + std::abs(r.distance));
    EXPECT_NEAR(out[k].distance, r.distance, tol) << k;
    EXPECT_LT((out[k].p_WA - r.p_WA).norm(), 1e-15 * 4) << k;
    EXPECT_LT((out[k].p_WB - r.p_WB).norm(), 1e-15 * 4) << k;
    EXPECT_LT((out[k].nhat_BA_W - r.nhat_BA_W).norm(), 1e-14) << k;
    EXPECT_EQ(out[k].normal_well_defined, r.normal_well_defined) << k;
    EXPECT_NEAR(out[k].s, r.s, 1e-15) << k;
    EXPECT_NEAR(out[k].t, r.t, 1e-15) << k;
    general += k % 7 == 0 || k % 7 == 2 || k % 7 == 4 || k % 7 == 6;
  }
  EXPECT_GT(general, 1000);
  EXPECT_EQ(out.back().distance, 0.0);  // the pair left out was not written
}
