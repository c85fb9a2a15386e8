// Capsule vs external shapes through FCL (compared with the analytic kernel and with brute-force
// long-double references), and capsule fitting.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "capstack/geometry/capsule_distance.hpp"
#include "capstack/geometry/capsule_fit.hpp"
#include "capstack/geometry/shape_distance.hpp"

namespace cg = capstack::geometry;
using V3 = Eigen::Vector3d;
using Iso = Eigen::Isometry3d;

namespace {

using LD = long double;
using V3L = Eigen::Matrix<long double, 3, 1>;

V3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return V3(n(rng), n(rng), n(rng)).normalized();
}

Iso random_pose(std::mt19937_64& rng, double box) {
  std::uniform_real_distribution<double> u(-box, box);
  std::uniform_real_distribution<double> ang(0.0, 3.14159);
  Iso X = Iso::Identity();
  X.linear() = Eigen::AngleAxisd(ang(rng), random_unit(rng)).toRotationMatrix();
  X.translation() = V3(u(rng), u(rng), u(rng));
  return X;
}

cg::CapsuleSegment random_capsule(std::mt19937_64& rng, double box, double rmax = 0.1) {
  std::uniform_real_distribution<double> u(-box, box);
  std::uniform_real_distribution<double> len(0.05, 0.5);
  std::uniform_real_distribution<double> rad(0.01, rmax);
  const V3 c(u(rng), u(rng), u(rng));
  const V3 half = 0.5 * len(rng) * random_unit(rng);
  return {c - half, c + half, rad(rng)};
}

double point_segment(const V3& p, const V3& a, const V3& b) {
  const V3L pl = p.cast<LD>(), al = a.cast<LD>(), d = (b - a).cast<LD>();
  const LD dd = d.squaredNorm();
  const LD t = dd > 0 ? std::clamp((pl - al).dot(d) / dd, 0.0L, 1.0L) : 0.0L;
  return static_cast<double>((al + t * d - pl).norm());
}

// --- Box references, in the box frame, long double. ---
struct BoxFrameSegment {
  V3L P, Q, half;
};

BoxFrameSegment to_box_frame(const cg::CapsuleSegment& c, const cg::Box& box, const Iso& X_WS) {
  const Eigen::Matrix<LD, 3, 3> R = X_WS.linear().cast<LD>();
  const V3L t = X_WS.translation().cast<LD>();
  return {R.transpose() * (c.p0.cast<LD>() - t), R.transpose() * (c.p1.cast<LD>() - t),
          box.size.cast<LD>() / 2};
}

LD point_box(const V3L& p, const V3L& half) {
  return (p - p.cwiseMax(-half).cwiseMin(half)).norm();
}

// Segment-box distance (0 if intersecting): golden section of the convex s -> dist(S(s), box).
LD segment_box_ref(const BoxFrameSegment& b) {
  auto g = [&](LD s) { return point_box(b.P + s * (b.Q - b.P), b.half); };
  const LD k = (std::sqrt(5.0L) - 1) / 2;
  LD lo = 0, hi = 1, x1 = hi - k, x2 = lo + k, f1 = g(x1), f2 = g(x2);
  for (int i = 0; i < 200; ++i) {
    if (f1 <= f2) {
      hi = x2, x2 = x1, f2 = f1, x1 = hi - k * (hi - lo), f1 = g(x1);
    } else {
      lo = x1, x1 = x2, f1 = f2, x2 = lo + k * (hi - lo), f2 = g(x2);
    }
  }
  LD best = std::min({g(0), g(1), f1, f2});
  for (int i = 0; i <= 1000; ++i) best = std::min(best, g(LD(i) / 1000));  // dense check
  return best;
}

// Penetration depth of an intersecting segment, independently of any axis reasoning: the
// segment S translated by t meets the box B iff t is in M = B - S = conv{corner - P, corner - Q}.
// PD = distance from the origin to the boundary of M = min over M's facet planes of their offset.
// Facet planes by brute force: every plane through 3 of the 16 points with all points on one side.
LD penetration_ref(const BoxFrameSegment& b) {
  std::vector<V3L> pts;
  for (int m = 0; m < 8; ++m) {
    const V3L corner((m & 1 ? 1 : -1) * b.half.x(), (m & 2 ? 1 : -1) * b.half.y(),
                     (m & 4 ? 1 : -1) * b.half.z());
    pts.push_back(corner - b.P);
    pts.push_back(corner - b.Q);
  }
  LD best = 1e30L;
  const std::size_t n = pts.size();
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j)
      for (std::size_t k = j + 1; k < n; ++k) {
        V3L nrm = (pts[j] - pts[i]).cross(pts[k] - pts[i]);
        const LD len = nrm.norm();
        if (len < 1e-12L) continue;
        nrm /= len;
        const LD off = nrm.dot(pts[i]);
        LD lo = 0, hi = 0;
        for (const V3L& p : pts) lo = std::min(lo, nrm.dot(p) - off), hi = std::max(hi, nrm.dot(p) - off);
        if (hi <= 1e-15L) best = std::min(best, off);     // all below: outward normal nrm
        if (lo >= -1e-15L) best = std::min(best, -off);   // all above: outward normal -nrm
      }
  return best;
}

void expect_box_witnesses(const cg::CapsuleSegment& c, const cg::Box& box, const Iso& X_WS,
                          const cg::SignedDistancePair& r, double tol) {
  EXPECT_NEAR(r.nhat_BA_W.norm(), 1.0, 1e-12);
  EXPECT_LE((r.p_WA - r.p_WB - r.distance * r.nhat_BA_W).norm(), tol);
  EXPECT_NEAR(point_segment(r.p_WA, c.p0, c.p1), c.radius, tol);
  // p_WB on the box's boundary plane along n: inside the box (closed) ...
  const V3 pB_S = X_WS.inverse() * r.p_WB;
  EXPECT_TRUE(((pB_S.cwiseAbs() - box.size / 2).array() <= tol).all()) << pB_S.transpose();
  if (r.distance > 0) {
    // ... and on its surface when separated.
    EXPECT_NEAR(((pB_S.cwiseAbs() - box.size / 2).maxCoeff()), 0.0, tol);
  }
}

}  // namespace

TEST(ShapeDistance, FclCapsuleCapsuleAgreesWithAnalyticWhenSeparated) {
  std::mt19937_64 rng(123);
  cg::CapsuleShapeDistance q;
  double worst_d = 0, worst_p = 0, worst_n = 0;
  int separated = 0;
  for (int i = 0; i < 3000; ++i) {
    const cg::CapsuleSegment A = random_capsule(rng, 0.5);
    const Iso X_WS = random_pose(rng, 0.5);
    const cg::Capsule shape{0.05 + 0.05 * (i % 3), 0.1 + 0.1 * (i % 4)};
    const auto an = q.compute(A, shape, X_WS, cg::ShapeDistanceMethod::kPreferAnalytic);
    const cg::CapsuleSegment B{X_WS * V3(0, 0, -shape.length / 2),
                               X_WS * V3(0, 0, shape.length / 2), shape.radius};
    const auto direct = cg::closest_points_capsule_capsule(A, B);
    EXPECT_EQ(an.distance, direct.distance);
    const auto fc = q.compute(A, shape, X_WS, cg::ShapeDistanceMethod::kFcl);
    if (an.distance <= 1e-9) {
      // Contact or penetration: kFcl falls back to the analytic kernel.
      EXPECT_NEAR(fc.distance, an.distance, 1e-12) << i;
      continue;
    }
    ++separated;
    worst_d = std::max(worst_d, std::abs(fc.distance - an.distance));
    worst_p = std::max({worst_p, (fc.p_WA - an.p_WA).norm(), (fc.p_WB - an.p_WB).norm()});
    worst_n = std::max(worst_n, (fc.nhat_BA_W - an.nhat_BA_W).norm());
    EXPECT_NEAR(fc.s, an.s, 1e-6);
    EXPECT_NEAR(fc.t, an.t, 1e-6);
  }
  EXPECT_GT(separated, 1500);
  EXPECT_LE(worst_d, 1e-9);
  EXPECT_LE(worst_p, 1e-6);
  EXPECT_LE(worst_n, 1e-6);
  std::printf("FCL vs analytic capsule-capsule (%d separated): |dd| %.3g m, |dp| %.3g m, |dn| %.3g\n",
              separated, worst_d, worst_p, worst_n);
}

TEST(ShapeDistance, FclCapsuleSphereAgreesWithAnalyticWhenSeparated) {
  std::mt19937_64 rng(321);
  cg::CapsuleShapeDistance q;
  double worst_d = 0, worst_p = 0;
  int separated = 0;
  for (int i = 0; i < 3000; ++i) {
    const cg::CapsuleSegment A = random_capsule(rng, 0.5);
    const Iso X_WS = random_pose(rng, 0.5);
    const cg::Sphere shape{0.02 + 0.03 * (i % 4)};
    const auto an = q.compute(A, shape, X_WS);
    const V3 c = X_WS.translation();
    EXPECT_NEAR(an.distance, point_segment(c, A.p0, A.p1) - A.radius - shape.radius, 1e-15);
    const auto fc = q.compute(A, shape, X_WS, cg::ShapeDistanceMethod::kFcl);
    if (an.distance <= 1e-9) {
      EXPECT_NEAR(fc.distance, an.distance, 1e-12);
      continue;
    }
    ++separated;
    worst_d = std::max(worst_d, std::abs(fc.distance - an.distance));
    worst_p = std::max({worst_p, (fc.p_WA - an.p_WA).norm(), (fc.p_WB - an.p_WB).norm()});
  }
  EXPECT_GT(separated, 1500);
  EXPECT_LE(worst_d, 1e-9);
  EXPECT_LE(worst_p, 1e-6);
  std::printf("FCL vs analytic capsule-sphere (%d separated): |dd| %.3g m, |dp| %.3g m\n",
              separated, worst_d, worst_p);
}

TEST(ShapeDistance, ResultIsClearedBetweenFclQueries) {
  // fcl::DistanceResult keeps the minimum over calls unless cleared: a near query followed by a
  // far one must report the far distance.
  cg::CapsuleShapeDistance q;
  const cg::CapsuleSegment A{V3(0, 0, 0), V3(0, 0, 0.2), 0.05};
  cg::SignedDistancePair out;
  ASSERT_TRUE(q.fcl_distance(A, cg::Sphere{0.1}, Iso(Eigen::Translation3d(0.3, 0, 0.1)), out));
  EXPECT_NEAR(out.distance, 0.15, 1e-12);
  ASSERT_TRUE(q.fcl_distance(A, cg::Sphere{0.1}, Iso(Eigen::Translation3d(2.0, 0, 0.1)), out));
  EXPECT_NEAR(out.distance, 1.85, 1e-12);
  ASSERT_TRUE(q.fcl_distance(A, cg::Box{V3(0.2, 0.2, 0.2)}, Iso(Eigen::Translation3d(0.3, 0, 0.1)), out));
  ASSERT_TRUE(q.fcl_distance(A, cg::Box{V3(0.2, 0.2, 0.2)}, Iso(Eigen::Translation3d(1.3, 0, 0.1)), out));
  EXPECT_NEAR(out.distance, 1.15, 1e-6);
  EXPECT_FALSE(q.fcl_distance(A, cg::Sphere{0.1}, Iso(Eigen::Translation3d(0.1, 0, 0.1)), out));
}

TEST(ShapeDistance, BoxSeparatedMatchesBruteForce) {
  // The analytic piecewise-quadratic path (default) and FCL's GJK (kFcl) on the same cases.
  for (const auto method : {cg::ShapeDistanceMethod::kPreferAnalytic, cg::ShapeDistanceMethod::kFcl}) {
    const bool fcl = method == cg::ShapeDistanceMethod::kFcl;
    const double tol = fcl ? 1e-9 : 1e-12;  // GJK distance_tolerance 1e-9 (measured ~2.4e-13 m)
    std::mt19937_64 rng(2024);
    cg::CapsuleShapeDistance q;
    std::uniform_real_distribution<double> side(0.05, 0.6);
    double worst = 0;
    int count = 0, capsule_penetrating = 0;
    for (int i = 0; i < 3000; ++i) {
      const cg::Box box{V3(side(rng), side(rng), side(rng))};
      const Iso X_WS = random_pose(rng, 0.3);
      const cg::CapsuleSegment A = random_capsule(rng, 0.8, 0.15);
      const BoxFrameSegment b = to_box_frame(A, box, X_WS);
      const LD ref_seg = segment_box_ref(b);
      if (ref_seg < 1e-6L) continue;  // intersecting segments are tested below
      ++count;
      const auto r = q.compute(A, box, X_WS, method);
      const double ref = static_cast<double>(ref_seg) - A.radius;
      worst = std::max(worst, std::abs(r.distance - ref));
      EXPECT_NEAR(r.distance, ref, tol) << i << (fcl ? " fcl" : " analytic");
      expect_box_witnesses(A, box, X_WS, r, 1e-9);
      capsule_penetrating += r.distance < 0;
    }
    EXPECT_GT(count, 1500);
    EXPECT_GT(capsule_penetrating, 50);  // capsule in the box while its segment is outside
    std::printf("capsule-box separated segment, %s (%d cases, %d capsule-penetrating): max |err| %.3g m\n",
                fcl ? "fcl" : "analytic", count, capsule_penetrating, worst);
  }
}

TEST(ShapeDistance, FclBoxDistanceNeverOverestimatesFaceParallelSegments) {
  // The failure of issue 26: GJK stopping early on a segment parallel to a box face reported too
  // large a distance (up to 0.33 m on FCL's own cases). kFcl must agree with the exact distance
  // from above and below on segments along a box axis, the centre often on a face's mid-plane.
  std::mt19937_64 rng(26);
  cg::CapsuleShapeDistance q;
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  std::uniform_real_distribution<double> len(0.1, 2.0);
  const cg::Box box{V3(0.5, 1.0, 2.0)};
  const Iso X_WS = random_pose(rng, 0.5);
  double worst = 0;
  int count = 0;
  for (int i = 0; i < 3000; ++i) {
    V3 c(u(rng), u(rng), u(rng));
    if (i % 3 == 0) c[i % 2] = 0.0;
    if (i % 5 == 0) c = (4 * c).array().round() / 4;
    V3 dir = V3::Zero();
    dir[i % 3] = i % 2 ? 1.0 : -1.0;
    const double half = 0.5 * len(rng);
    const cg::CapsuleSegment A{X_WS * V3(c - half * dir), X_WS * V3(c + half * dir), 0.05};
    const BoxFrameSegment b = to_box_frame(A, box, X_WS);
    const LD ref_seg = segment_box_ref(b);
    if (ref_seg < 1e-6L) continue;
    ++count;
    const double ref = static_cast<double>(ref_seg) - A.radius;
    const auto r = q.compute(A, box, X_WS, cg::ShapeDistanceMethod::kFcl);
    worst = std::max(worst, std::abs(r.distance - ref));
    EXPECT_NEAR(r.distance, ref, 1e-9) << i;
    expect_box_witnesses(A, box, X_WS, r, 1e-9);
  }
  EXPECT_GT(count, 1500);
  std::printf("capsule-box, face-parallel segments, fcl (%d cases): max |err| %.3g m\n", count, worst);
}

TEST(ShapeDistance, BoxPenetrationDepthIsExact) {
  std::mt19937_64 rng(77);
  cg::CapsuleShapeDistance q;
  std::uniform_real_distribution<double> side(0.1, 0.6);
  double worst = 0;
  int count = 0;
  for (int i = 0; i < 1500; ++i) {
    const cg::Box box{V3(side(rng), side(rng), side(rng))};
    const Iso X_WS = random_pose(rng, 0.1);
    const cg::CapsuleSegment A = random_capsule(rng, 0.3, 0.1);
    const BoxFrameSegment b = to_box_frame(A, box, X_WS);
    if (segment_box_ref(b) > 0) continue;
    ++count;
    const auto r = q.compute(A, box, X_WS);
    const double depth = static_cast<double>(penetration_ref(b));
    EXPECT_NEAR(-(r.distance + A.radius), depth, 1e-14) << i;
    worst = std::max(worst, std::abs(r.distance + A.radius + depth));
    expect_box_witnesses(A, box, X_WS, r, 1e-12);
    // Moving the capsule by our depth along our normal just separates its segment from the box
    // (so the depth is not too small, and the normal is a valid separating direction).
    const double ours = -(r.distance + A.radius);
    for (double extra : {-1e-9, 1e-9}) {
      cg::CapsuleSegment moved = A;
      const V3 t = (ours + extra) * r.nhat_BA_W;
      moved.p0 += t, moved.p1 += t;
      const LD after = segment_box_ref(to_box_frame(moved, box, X_WS));
      if (extra < 0) {
        EXPECT_EQ(after, 0.0L) << i;
      } else {
        EXPECT_GT(after, 0.0L) << i;
      }
    }
  }
  EXPECT_GT(count, 400);
  std::printf("capsule-box penetration (%d cases): max |depth err| %.3g m\n", count, worst);
}

TEST(ShapeDistance, BoxFaceContactAndDeepInside) {
  cg::CapsuleShapeDistance q;
  const cg::Box box{V3(2, 2, 2)};
  // Segment parallel to the top face, 0.1 below it, sticking out in +x: n = +z, p_WA above the
  // part of the segment that is inside the box.
  const cg::CapsuleSegment A{V3(0.5, 0, 0.9), V3(10, 0, 0.9), 0.05};
  const auto r = q.compute(A, box, Iso::Identity());
  EXPECT_NEAR(r.distance, -0.15, 1e-15);
  EXPECT_LE((r.nhat_BA_W - V3::UnitZ()).norm(), 1e-15);
  EXPECT_NEAR(r.p_WA.x(), 0.75, 1e-15);
  EXPECT_NEAR(r.p_WB.z(), 1.0, 1e-15);
  // Separated above the face.
  const cg::CapsuleSegment up{V3(-0.5, 0, 1.5), V3(0.5, 0, 1.6), 0.1};
  const auto s = q.compute(up, box, Iso::Identity());
  EXPECT_NEAR(s.distance, 0.4, 1e-9);
  EXPECT_LE((s.nhat_BA_W - V3::UnitZ()).norm(), 1e-6);
  // Point at the centre of a cube: all face axes tie; the hint picks the face.
  const cg::CapsuleSegment c{V3(0, 0, 0), V3(0, 0, 0), 0.1};
  const auto t = q.compute(c, box, Iso::Identity(), cg::ShapeDistanceMethod::kPreferAnalytic,
                           V3(0, -1, 0.1));
  EXPECT_FALSE(t.normal_well_defined);
  EXPECT_EQ(t.nhat_BA_W, -V3::UnitY());
  EXPECT_NEAR(t.distance, -1.1, 1e-15);
}

TEST(CapsuleFit, SphereAndCapsuleAreExact) {
  Iso X = Iso::Identity();
  X.translation() = V3(1, 2, 3);
  X.linear() = Eigen::AngleAxisd(0.5, V3(1, 1, 0).normalized()).toRotationMatrix();
  const auto s = cg::fit_capsule(cg::Sphere{0.3}, X);
  EXPECT_EQ(s.p0, s.p1);
  EXPECT_LE((s.p0 - V3(1, 2, 3)).norm(), 1e-15);
  EXPECT_EQ(s.radius, 0.3);
  const auto c = cg::fit_capsule(cg::Capsule{0.1, 0.4}, X);
  EXPECT_LE((c.p1 - X * V3(0, 0, 0.2)).norm(), 1e-15);
  EXPECT_LE((c.p0 - X * V3(0, 0, -0.2)).norm(), 1e-15);
  EXPECT_EQ(c.radius, 0.1);
}

TEST(CapsuleFit, BoxFitCoversAndIsTight) {
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> side(0.01, 0.5);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (int i = 0; i < 300; ++i) {
    const cg::Box box{V3(side(rng), side(rng), side(rng))};
    const Iso X = random_pose(rng, 1.0);
    for (auto obj : {cg::CapsuleFitObjective::kMinVolume, cg::CapsuleFitObjective::kTightRadius}) {
      const auto c = cg::fit_capsule(box, X, obj);
      // Axis along the longest side.
      Eigen::Index k = 0;
      box.size.maxCoeff(&k);
      const V3 axis_L = X.linear().col(k);
      if ((c.p1 - c.p0).norm() > 1e-9) {
        EXPECT_NEAR(std::abs((c.p1 - c.p0).normalized().dot(axis_L)), 1.0, 1e-12);
      }
      // Covers all corners; the farthest corner is on the surface (tight).
      double worst = -1e9;
      for (int m = 0; m < 8; ++m) {
        const V3 corner = 0.5 * V3((m & 1 ? 1 : -1) * box.size.x(), (m & 2 ? 1 : -1) * box.size.y(),
                                   (m & 4 ? 1 : -1) * box.size.z());
        worst = std::max(worst, point_segment(X * corner, c.p0, c.p1) - c.radius);
      }
      EXPECT_LE(worst, 1e-12);
      EXPECT_GE(worst, -1e-9);
      for (int m = 0; m < 50; ++m) {
        const V3 p = V3(u(rng), u(rng), u(rng)).cwiseProduct(box.size);
        EXPECT_LE(point_segment(X * p, c.p0, c.p1), c.radius + 1e-12);
      }
    }
    const auto tight = cg::fit_capsule(box, X, cg::CapsuleFitObjective::kTightRadius);
    const auto minv = cg::fit_capsule(box, X, cg::CapsuleFitObjective::kMinVolume);
    EXPECT_LE(cg::capsule_volume(minv.radius, (minv.p1 - minv.p0).norm()),
              cg::capsule_volume(tight.radius, (tight.p1 - tight.p0).norm()) * (1 + 1e-12));
  }
  // A long box: tight fit radius = half diagonal of the cross-section, segment = full length.
  const auto t = cg::fit_capsule(cg::Box{V3(0.06, 0.08, 1.0)}, Iso::Identity(),
                                 cg::CapsuleFitObjective::kTightRadius);
  EXPECT_NEAR(t.radius, 0.05, 1e-15);
  EXPECT_NEAR((t.p1 - t.p0).norm(), 1.0, 1e-15);
}

TEST(CapsuleFit, CylinderFitCoversRimsAndMinimisesVolume) {
  for (const cg::Cylinder cyl : {cg::Cylinder{0.05, 0.3}, cg::Cylinder{0.1, 0.05},
                                 cg::Cylinder{0.2, 0.0}, cg::Cylinder{0.0, 0.4}}) {
    Iso X = Iso::Identity();
    X.linear() = Eigen::AngleAxisd(1.0, V3(0, 1, 0)).toRotationMatrix();
    X.translation() = V3(0.1, 0.2, 0.3);
    const auto c = cg::fit_capsule(cyl, X);
    double worst = -1e9;
    for (int k = 0; k < 360; ++k) {
      const double a = k * 3.14159265358979 / 180;
      for (double z : {-cyl.length / 2, cyl.length / 2}) {
        const V3 p = X * V3(cyl.radius * std::cos(a), cyl.radius * std::sin(a), z);
        worst = std::max(worst, point_segment(p, c.p0, c.p1) - c.radius);
      }
    }
    EXPECT_LE(worst, 1e-12);
    EXPECT_GE(c.radius, cyl.radius);
    // Same axis.
    if ((c.p1 - c.p0).norm() > 1e-9) {
      EXPECT_NEAR(std::abs((c.p1 - c.p0).normalized().dot(X.linear().col(2))), 1.0, 1e-12);
    }
    // Locally minimal volume within the covering family (R, h(R)).
    const double H = cyl.length / 2;
    auto vol = [&](double R) {
      const double h = std::max(0.0, H - std::sqrt(std::max(0.0, R * R - cyl.radius * cyl.radius)));
      return cg::capsule_volume(R, 2 * h);
    };
    const double v = cg::capsule_volume(c.radius, (c.p1 - c.p0).norm());
    for (double dR : {-1e-4, -1e-6, 1e-6, 1e-4}) {
      if (c.radius + dR >= cyl.radius) {
        EXPECT_GE(vol(c.radius + dR), v * (1 - 1e-9)) << dR;
      }
    }
  }
}
