// Segment-segment closest points against long-double references:
//  * ref_golden: golden-section search over s of g(s) = min_t |A(s) - B(t)| (convex in s; the
//    inner minimum is an exact clamped projection), 200 iterations in long double;
//  * ref_cases: exact case analysis (interior stationary point via the cross-product formula,
//    plus the four edge minima), in long double.
// Every candidate of both is a feasible pair of points, so each reference is an upper bound on
// the true distance; the reference used is their minimum.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cstdio>
#include <string>
#include <cmath>
#include <random>

#include "capstack/geometry/segment_distance.hpp"

namespace cg = capstack::geometry;

namespace {

using LD = long double;
using V3 = Eigen::Vector3d;
using V3L = Eigen::Matrix<long double, 3, 1>;

V3L to_ld(const V3& v) { return v.cast<long double>(); }

LD clamp01(LD x) { return std::clamp(x, 0.0L, 1.0L); }

LD point_segment(const V3L& p, const V3L& a, const V3L& d) {
  const LD dd = d.squaredNorm();
  const LD t = dd > 0 ? clamp01((p - a).dot(d) / dd) : 0.0L;
  return (a + t * d - p).norm();
}

struct Seg {
  V3 p;
  V3 q;
};

LD eval_ld(const Seg& A, const Seg& B, LD s, LD t) {
  const V3L pA = to_ld(A.p), pB = to_ld(B.p);
  return (pA + s * (to_ld(A.q) - pA) - pB - t * (to_ld(B.q) - pB)).norm();
}

LD ref_golden(const Seg& A, const Seg& B) {
  const V3L pA = to_ld(A.p), dA = to_ld(A.q) - pA, pB = to_ld(B.p), dB = to_ld(B.q) - pB;
  auto g = [&](LD s) { return point_segment(pA + s * dA, pB, dB); };
  const LD k = (std::sqrt(5.0L) - 1.0L) / 2.0L;
  LD lo = 0, hi = 1, x1 = hi - k * (hi - lo), x2 = lo + k * (hi - lo);
  LD f1 = g(x1), f2 = g(x2);
  for (int i = 0; i < 200; ++i) {
    if (f1 <= f2) {
      hi = x2, x2 = x1, f2 = f1, x1 = hi - k * (hi - lo), f1 = g(x1);
    } else {
      lo = x1, x1 = x2, f1 = f2, x2 = lo + k * (hi - lo), f2 = g(x2);
    }
  }
  return std::min({g(0), g(1), f1, f2});
}

LD ref_cases(const Seg& A, const Seg& B) {
  const V3L pA = to_ld(A.p), dA = to_ld(A.q) - pA, pB = to_ld(B.p), dB = to_ld(B.q) - pB;
  LD best = std::min({point_segment(pA, pB, dB), point_segment(pA + dA, pB, dB),
                      point_segment(pB, pA, dA), point_segment(pB + dB, pA, dA)});
  const V3L n = dA.cross(dB), r = pA - pB;
  const LD nn = n.squaredNorm();
  if (nn > 0) {
    const LD s = dB.cross(r).dot(n) / nn, t = dA.cross(r).dot(n) / nn;
    if (s >= 0 && s <= 1 && t >= 0 && t <= 1) best = std::min(best, eval_ld(A, B, s, t));
  }
  return best;
}

LD reference(const Seg& A, const Seg& B) { return std::min(ref_golden(A, B), ref_cases(A, B)); }

// Size of the configuration: the error bound scales with it (not with |coordinates|).
double config_size(const Seg& A, const Seg& B) {
  return (A.p - B.p).norm() + (A.q - A.p).norm() + (B.q - B.p).norm();
}

cg::SegmentClosestPoints run(const Seg& A, const Seg& B) {
  return cg::closest_points_segment_segment(A.p.data(), A.q.data(), B.p.data(), B.q.data());
}

// Relative bound we claim: |d - d_exact| <= kRelTol * size (+ an absolute floor for size 0).
constexpr double kRelTol = 1e-15;

struct ErrorStats {
  double max_rel = 0.0;
};

// Checks one case thoroughly; returns |error| / size.
double check(const Seg& A, const Seg& B, const char* what) {
  const cg::SegmentClosestPoints r = run(A, B);
  const double size = config_size(A, B);
  const double tol = kRelTol * size + 1e-300;
  EXPECT_GE(r.s, 0.0) << what;
  EXPECT_LE(r.s, 1.0) << what;
  EXPECT_GE(r.t, 0.0) << what;
  EXPECT_LE(r.t, 1.0) << what;
  // Reported distance matches the points it reports...
  const LD at_st = eval_ld(A, B, r.s, r.t);
  EXPECT_NEAR(r.distance, static_cast<double>(at_st), tol) << what;
  // ...v is A(s) - B(t)...
  const V3L pA = to_ld(A.p), pB = to_ld(B.p);
  const V3L v_ref = pA + LD(r.s) * (to_ld(A.q) - pA) - pB - LD(r.t) * (to_ld(B.q) - pB);
  EXPECT_LE((V3L(r.v[0], r.v[1], r.v[2]) - v_ref).norm(), LD(tol)) << what;
  // ...and is the minimum.
  const LD ref = reference(A, B);
  const double err = std::abs(r.distance - static_cast<double>(ref));
  EXPECT_LE(err, tol) << what << " d=" << r.distance << " ref=" << static_cast<double>(ref)
                      << " size=" << size;
  return size > 0 ? err / size : err;
}

V3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  V3 v(n(rng), n(rng), n(rng));
  return v.normalized();
}

// The textbook Ericson algorithm (det = a c - b^2, as in FCL 0.7), to show the reference and
// the tolerance detect its near-parallel failure.
double textbook_distance(const Seg& A, const Seg& B) {
  const V3 d1 = A.q - A.p, d2 = B.q - B.p, r = A.p - B.p;
  const double a = d1.dot(d1), e = d2.dot(d2), f = d2.dot(r), c = d1.dot(r), b = d1.dot(d2);
  const double denom = a * e - b * b;
  double s = denom > 1e-16 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
  double t = (b * s + f) / e;
  if (t < 0) {
    t = 0, s = std::clamp(-c / a, 0.0, 1.0);
  } else if (t > 1) {
    t = 1, s = std::clamp((b - c) / a, 0.0, 1.0);
  }
  return (r + s * d1 - t * d2).norm();
}

}  // namespace

TEST(SegmentDistance, RandomPairsMatchLongDoubleReference) {
  std::mt19937_64 rng(20240601);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_real_distribution<double> len(0.0, 1.0);
  double max_rel = 0.0;
  for (int i = 0; i < 20000; ++i) {
    Seg A{V3(u(rng), u(rng), u(rng)), V3::Zero()};
    Seg B{V3(u(rng), u(rng), u(rng)), V3::Zero()};
    A.q = A.p + len(rng) * random_unit(rng);
    B.q = B.p + len(rng) * random_unit(rng);
    max_rel = std::max(max_rel, check(A, B, "random"));
  }
  RecordProperty("max_rel_error", std::to_string(max_rel));
  std::printf("random: max |err|/size = %.3g\n", max_rel);
}

TEST(SegmentDistance, RandomPairsFarFromOrigin) {
  // Coordinates around 1e3 m: the bound stays relative to the configuration size.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double max_rel = 0.0;
  double max_abs = 0.0;
  for (int i = 0; i < 5000; ++i) {
    const V3 offset = 1e3 * V3(u(rng), u(rng), u(rng));
    const double scale = (i % 2 == 0) ? 1.0 : 1e3;  // unit-size links or kilometre-size scenes
    Seg A{offset + scale * V3(u(rng), u(rng), u(rng)), V3::Zero()};
    Seg B{offset + scale * V3(u(rng), u(rng), u(rng)), V3::Zero()};
    A.q = A.p + scale * random_unit(rng);
    B.q = B.p + scale * random_unit(rng);
    max_rel = std::max(max_rel, check(A, B, "far"));
    max_abs = std::max(max_abs, std::abs(run(A, B).distance -
                                         static_cast<double>(reference(A, B))));
  }
  std::printf("far: max |err|/size = %.3g, max |err| = %.3g m\n", max_rel, max_abs);
}

TEST(SegmentDistance, DenseSamplingFindsNothingCloser) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 300; ++i) {
    Seg A{V3(u(rng), u(rng), u(rng)), V3(u(rng), u(rng), u(rng))};
    Seg B{V3(u(rng), u(rng), u(rng)), V3(u(rng), u(rng), u(rng))};
    if (i % 3 == 0) B.q = B.p + (A.q - A.p) * 0.7 + 1e-9 * V3(u(rng), u(rng), u(rng));
    const double d = run(A, B).distance;
    LD best = 1e30L;
    constexpr int kN = 120;
    for (int a = 0; a <= kN; ++a)
      for (int b = 0; b <= kN; ++b) best = std::min(best, eval_ld(A, B, LD(a) / kN, LD(b) / kN));
    EXPECT_LE(d, static_cast<double>(best) + kRelTol * config_size(A, B)) << i;
  }
}

TEST(SegmentDistance, ParallelAndAntiParallelOverlapUsesMidpoint) {
  // A along x from 0 to 2, B parallel 0.5 above from 1 to 3: overlap [1, 2], midpoint x = 1.5.
  const Seg A{V3(0, 0, 0), V3(2, 0, 0)};
  for (bool anti : {false, true}) {
    const Seg B = anti ? Seg{V3(3, 0, 0.5), V3(1, 0, 0.5)} : Seg{V3(1, 0, 0.5), V3(3, 0, 0.5)};
    const auto r = run(A, B);
    EXPECT_TRUE(r.parallel);
    EXPECT_DOUBLE_EQ(r.distance, 0.5);
    EXPECT_DOUBLE_EQ(r.s, 0.75);
    EXPECT_DOUBLE_EQ(r.t, anti ? 0.75 : 0.25);
    check(A, B, "parallel overlap");
  }
  // Collinear overlapping: distance exactly 0.
  const auto c = run(A, Seg{V3(1, 0, 0), V3(5, 0, 0)});
  EXPECT_EQ(c.distance, 0.0);
  EXPECT_DOUBLE_EQ(c.s, 0.75);
  // B contained in A: midpoint of B.
  const auto in = run(A, Seg{V3(0.5, 1, 0), V3(1.0, 1, 0)});
  EXPECT_DOUBLE_EQ(in.s, 0.375);
  EXPECT_DOUBLE_EQ(in.t, 0.5);
}

TEST(SegmentDistance, ParallelDisjointPicksFacingEndPoints) {
  const Seg A{V3(0, 0, 0), V3(1, 0, 0)};
  for (bool anti : {false, true}) {
    const Seg B = anti ? Seg{V3(4, 1, 0), V3(2, 1, 0)} : Seg{V3(2, 1, 0), V3(4, 1, 0)};
    const auto r = run(A, B);
    EXPECT_TRUE(r.parallel);
    EXPECT_DOUBLE_EQ(r.s, 1.0);
    EXPECT_DOUBLE_EQ(r.t, anti ? 1.0 : 0.0);
    EXPECT_DOUBLE_EQ(r.distance, std::sqrt(2.0));
  }
}

TEST(SegmentDistance, ParallelChoiceIsContinuousWhileSliding) {
  const Seg A{V3(0, 0, 0), V3(1, 0, 0)};
  double prev_s = -1;
  for (int i = 0; i <= 4000; ++i) {
    const double x = -2.0 + 4.0 * i / 4000.0;  // B slides from fully left to fully right of A
    const Seg B{V3(x, 0.2, 0.1), V3(x + 0.6, 0.2, 0.1)};
    const auto r = run(A, B);
    if (prev_s >= 0) {
      EXPECT_LE(std::abs(r.s - prev_s), 1e-3 + 1e-12) << x;
    }
    prev_s = r.s;
    check(A, B, "sliding");
  }
}

TEST(SegmentDistance, ZeroLengthSegments) {
  const Seg P{V3(1, 2, 3), V3(1, 2, 3)};
  const Seg Q{V3(1, 2, 5), V3(1, 2, 5)};
  EXPECT_DOUBLE_EQ(run(P, Q).distance, 2.0);
  EXPECT_TRUE(run(P, Q).parallel);
  EXPECT_EQ(run(P, P).distance, 0.0);
  const Seg S{V3(0, 0, 0), V3(2, 0, 0)};
  const Seg pt{V3(0.5, 1, 0), V3(0.5, 1, 0)};
  auto r = run(S, pt);
  EXPECT_DOUBLE_EQ(r.s, 0.25);
  EXPECT_DOUBLE_EQ(r.distance, 1.0);
  r = run(pt, S);
  EXPECT_DOUBLE_EQ(r.t, 0.25);
  EXPECT_DOUBLE_EQ(r.distance, 1.0);
  r = run(Seg{V3(-1, 1, 0), V3(-1, 1, 0)}, S);  // beyond the end: clamps
  EXPECT_EQ(r.t, 0.0);
  EXPECT_DOUBLE_EQ(r.distance, std::sqrt(2.0));
  // Tiny but non-zero lengths go through the general path and stay exact.
  check(Seg{V3(0, 0, 0), V3(1e-200, 0, 0)}, S, "tiny");
  check(Seg{V3(0.3, 0.1, 0), V3(0.3, 0.1, 1e-170)}, S, "tiny2");
}

TEST(SegmentDistance, SharedEndPoints) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 1000; ++i) {
    const V3 shared(u(rng), u(rng), u(rng));
    const V3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
    const Seg variants[4][2] = {{{shared, a}, {shared, b}},
                                {{a, shared}, {shared, b}},
                                {{shared, a}, {b, shared}},
                                {{a, shared}, {b, shared}}};
    for (const auto& v : variants) {
      const auto r = run(v[0], v[1]);
      EXPECT_LE(r.distance, 4e-16 * config_size(v[0], v[1])) << i;
      check(v[0], v[1], "shared");
    }
  }
}

TEST(SegmentDistance, CrossingCentreLines) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_real_distribution<double> f(0.05, 0.95);
  for (int i = 0; i < 2000; ++i) {
    const V3 x(u(rng), u(rng), u(rng));  // crossing point
    const V3 da = random_unit(rng), db = random_unit(rng);
    const double sa = f(rng), sb = f(rng);
    const Seg A{x - sa * da, x + (1 - sa) * da};
    const Seg B{x - sb * db, x + (1 - sb) * db};
    const auto r = run(A, B);
    EXPECT_LE(r.distance, 1e-15 * config_size(A, B));
    check(A, B, "crossing");
  }
}

TEST(SegmentDistance, NearlyParallelDownTo1e16Radians) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_real_distribution<double> f(0.0, 1.0);
  double max_rel = 0.0;
  double max_abs_far = 0.0;
  for (double angle : {1e-3, 1e-5, 1e-7, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13, 1e-14, 1e-15, 1e-16}) {
    for (int i = 0; i < 400; ++i) {
      const V3 dir = random_unit(rng);
      V3 perp = dir.cross(random_unit(rng)).normalized();
      const V3 tilted = (std::cos(angle) * dir + std::sin(angle) * perp).normalized();
      const V3 offset_dir = dir.cross(perp);
      const double h = std::array<double, 4>{0.0, 1e-9, 1e-3, 0.2}[i % 4];
      const bool far = (i / 4) % 2 == 1;
      const V3 origin = far ? V3(1e3 * u(rng), 1e3 * u(rng), 1e3 * u(rng)) : V3(u(rng), u(rng), u(rng));
      const double la = 0.1 + f(rng), lb = 0.1 + f(rng);
      const double slide = 1.5 * u(rng);
      const Seg A{origin, origin + la * dir};
      const V3 b0 = origin + slide * dir + h * offset_dir + 1e-3 * u(rng) * perp;
      const Seg B = (i % 8 < 4) ? Seg{b0, b0 + lb * tilted} : Seg{b0 + lb * tilted, b0};
      max_rel = std::max(max_rel, check(A, B, ("nearly parallel angle*1e16 " + std::to_string(angle * 1e16) + " h " + std::to_string(h)).c_str()));
      if (far)
        max_abs_far = std::max(
            max_abs_far, std::abs(run(A, B).distance - static_cast<double>(reference(A, B))));
    }
  }
  std::printf("nearly parallel: max |err|/size = %.3g, max |err| (coords ~1e3) = %.3g m\n",
              max_rel, max_abs_far);
}

TEST(SegmentDistance, NearlyParallelCrossingLinesBeatTextbook) {
  // Lines crossing inside both segments at 1e-12 rad: the exact distance is ~0 and any wrong
  // point along the overlap costs ~angle * offset. The textbook algorithm's determinant is pure
  // rounding noise here; this test shows the reference/tolerance catch that.
  double worst_textbook = 0.0;
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 200; ++i) {
    const V3 dir = random_unit(rng);
    const V3 perp = dir.cross(random_unit(rng)).normalized();
    const double angle = 1e-8;
    const V3 tilted = std::cos(angle) * dir + std::sin(angle) * perp;
    const V3 x(u(rng), u(rng), u(rng));
    const Seg A{x - 0.9 * dir, x + 0.1 * dir};
    const Seg B{x - 0.1 * tilted, x + 0.9 * tilted};
    check(A, B, "nearly parallel crossing");
    worst_textbook = std::max(
        worst_textbook, std::abs(textbook_distance(A, B) - static_cast<double>(reference(A, B))));
  }
  EXPECT_GT(worst_textbook, 1e3 * kRelTol);  // the naive kernel would fail check()
  std::printf("textbook kernel worst error at 1e-8 rad: %.3g m\n", worst_textbook);
}

TEST(SegmentDistance, ExactlyParallelThroughThresholdIsContinuousInDistance) {
  // Distance must not jump when the angle crosses kParallelSine.
  const Seg A{V3(0, 0, 0), V3(1, 0, 0)};
  double prev = -1;
  for (int k = -200; k <= 200; ++k) {
    const double angle = 1e-16 * k / 50.0;
    const Seg B{V3(0.3, 0, 0.01), V3(0.3 + std::cos(angle), std::sin(angle), 0.01)};
    const double d = run(A, B).distance;
    if (prev >= 0) {
      EXPECT_NEAR(d, prev, 1e-15);
    }
    prev = d;
    check(A, B, "threshold");
  }
}
