// FCL 0.7's own capsule test cases (test_fcl_capsule_capsule.cpp, test_fcl_sphere_capsule.cpp,
// test_fcl_capsule_box_1.cpp, test_fcl_capsule_box_2.cpp, and the capsule-capsule cases of
// earlier FCL versions), with FCL's inputs, expected values and tolerances, run against every
// distance method capstack offers. Where capstack's convention differs from FCL's (see
// shape_distance.hpp, "Conventions that differ from FCL"), the test asserts the geometric truth
// instead: witness points on the surfaces, p_WA - p_WB = d n, distance equal to an exact
// (long-double) reference.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "capstack/geometry/capsule_batch.hpp"
#include "capstack/geometry/capsule_distance.hpp"
#include "capstack/geometry/segment_distance.hpp"
#include "capstack/geometry/shape_distance.hpp"
#include "exact_distance.hpp"

namespace cg = capstack::geometry;
using V3 = Eigen::Vector3d;
using Iso = Eigen::Isometry3d;

namespace {


constexpr double kPi = 3.14159265358979323846;
// FCL's constants<double>::eps_78(): its tolerance in the capsule-capsule tests.
const double kEps78 = std::pow(std::numeric_limits<double>::epsilon(), 7.0 / 8.0);

double point_segment(const V3& p, const V3& a, const V3& b) { return capstack::test::pointSegment(p, a, b); }

double segment_distance_ref(const V3& p0, const V3& q0, const V3& p1, const V3& q1) {
  return capstack::test::segmentSegment(p0, q0, p1, q1);
}

// A capsule shape at X_WS as a world segment.
cg::CapsuleSegment world_capsule(const cg::Capsule& c, const Iso& X_WS) {
  return {X_WS * V3(0, 0, -0.5 * c.length), X_WS * V3(0, 0, 0.5 * c.length), c.radius};
}

// Pose of the capsule shape (centre segment along local z) with centre segment [p, q].
Iso pose_of_segment(const V3& p, const V3& q) {
  Iso X = Iso::Identity();
  X.translation() = 0.5 * (p + q);
  const double L = (q - p).norm();
  if (L > 0) X.linear() = Eigen::Quaterniond::FromTwoVectors(V3::UnitZ(), (q - p) / L).toRotationMatrix();
  return X;
}

struct MethodResult {
  std::string method;
  cg::SignedDistancePair r;
};

// Capsule A against capsule/sphere B through every method: the capsule kernel, its three batched
// forms (5 copies of the pair, so that both a SIMD lane and the scalar tail are used), and
// CapsuleShapeDistance with kPreferAnalytic and kFcl. B is given both as the world segment B_W
// (kernels) and as shape + pose (CapsuleShapeDistance).
std::vector<MethodResult> capsule_methods(const cg::CapsuleSegment& A, const cg::CapsuleSegment& B_W,
                                 const cg::Shape& shape, const Iso& X_WS,
                                 const V3& hint = V3::Zero()) {
  std::vector<MethodResult> runs;
  runs.push_back({"kernel", cg::closest_points_capsule_capsule(A, B_W, hint)});

  constexpr std::size_t kCopies = 5;
  const bool has_hint = hint.squaredNorm() > 0;
  std::vector<cg::CapsuleSegment> as(kCopies, A), bs(kCopies, B_W);
  std::vector<V3> hints(kCopies, hint);
  std::vector<cg::SignedDistancePair> out(kCopies);
  cg::closest_points_capsule_capsule_batch(as, bs, out, has_hint ? std::span<const V3>(hints) : std::span<const V3>());
  runs.push_back({"batch[0]", out[0]});
  runs.push_back({"batch[4]", out[4]});

  const std::vector<cg::CapsuleSegment> caps{A, B_W};
  const std::vector<cg::CapsulePairIndex> idx(kCopies, cg::CapsulePairIndex{0, 1});
  cg::closest_points_capsule_pairs(caps, idx, out, has_hint ? std::span<const V3>(hints) : std::span<const V3>());
  runs.push_back({"pairs[0]", out[0]});
  runs.push_back({"pairs[4]", out[4]});

  const std::vector<cg::PreparedSegment> segs{cg::prepare_segment(A.p0.data(), A.p1.data()),
                                              cg::prepare_segment(B_W.p0.data(), B_W.p1.data())};
  const std::vector<double> radii{A.radius, B_W.radius};
  std::vector<cg::PreparedPairRef> refs;
  for (std::size_t k = 0; k < kCopies; ++k) refs.push_back({0, 1, &out[k], has_hint ? &hints[k] : nullptr});
  cg::closest_points_prepared_capsule_pairs(segs, radii, refs);
  runs.push_back({"prepared[0]", out[0]});
  runs.push_back({"prepared[4]", out[4]});

  cg::CapsuleShapeDistance q;
  runs.push_back({"kPreferAnalytic", q.compute(A, shape, X_WS, cg::ShapeDistanceMethod::kPreferAnalytic, hint)});
  runs.push_back({"kFcl", q.compute(A, shape, X_WS, cg::ShapeDistanceMethod::kFcl, hint)});
  return runs;
}

// Segment pair through every method: the raw segment kernel, and all capsule methods with radius 0
// (B posed as a zero-radius capsule shape, or a zero-radius sphere when it is a point).
std::vector<MethodResult> segment_methods(const V3& p0, const V3& q0, const V3& p1, const V3& q1) {
  const cg::SegmentClosestPoints c = cg::closest_points_segment_segment(p0.data(), q0.data(), p1.data(), q1.data());
  cg::SignedDistancePair seg;
  seg.distance = c.distance;
  seg.s = c.s;
  seg.t = c.t;
  seg.p_WA = p0 + c.s * (q0 - p0);
  seg.p_WB = p1 + c.t * (q1 - p1);
  if (c.distance > 0) seg.nhat_BA_W = V3(c.v[0], c.v[1], c.v[2]) / c.distance;
  std::vector<MethodResult> runs{{"segment", seg}};
  const cg::CapsuleSegment A{p0, q0, 0.0};
  const double L = (q1 - p1).norm();
  const Iso X = pose_of_segment(p1, q1);
  const cg::Shape shape = L > 0 ? cg::Shape(cg::Capsule{0.0, L}) : cg::Shape(cg::Sphere{0.0});
  for (MethodResult& r : capsule_methods(A, {p1, q1, 0.0}, shape, X)) runs.push_back(std::move(r));
  return runs;
}

// The posed-shape methods see B through a rotation: their points carry its rounding.
bool posed(const MethodResult& r) { return r.method == "kPreferAnalytic" || r.method == "kFcl"; }

// Geometric truth of any result against capsules/spheres A, B (world segments).
void expect_truth(const cg::CapsuleSegment& A, const cg::CapsuleSegment& B, const MethodResult& run, double exact,
                  double tol) {
  const cg::SignedDistancePair& r = run.r;
  SCOPED_TRACE(run.method);
  EXPECT_NEAR(r.distance, exact, tol);
  EXPECT_NEAR(r.nhat_BA_W.norm(), 1.0, 1e-15);
  EXPECT_NEAR(point_segment(r.p_WA, A.p0, A.p1), A.radius, tol);
  EXPECT_NEAR(point_segment(r.p_WB, B.p0, B.p1), B.radius, tol);
  EXPECT_LE((r.p_WA - r.p_WB - r.distance * r.nhat_BA_W).norm(), tol);
}

void expect_point(const V3& actual, const V3& expected, double tol, const char* what) {
  EXPECT_LE((actual - expected).lpNorm<Eigen::Infinity>(), tol)
      << what << " = " << actual.transpose() << ", expected " << expected.transpose();
}

void print_row(const char* fcl_case, const MethodResult& run, double expected) {
  std::printf("  %-44s %-16s d = %-22.17g expected %-10.6g err %.2g\n", fcl_case, run.method.c_str(), run.r.distance,
              expected, std::abs(run.r.distance - expected));
}

// ---------------------------------------------------------------------------------------------
// test_fcl_capsule_capsule.cpp, SegmentSegmentNearestPtTest (double): FCL's
// closestPtSegmentSegment(); here the segment kernel and every capsule method with radius 0.
// FCL's exact checks (EXPECT_EQ, CompareMatrices without tolerance) are asserted to 4 ulp of the
// configuration: capstack forms witness points as p0 + s (q0 - p0), exact to rounding.

struct SegmentCase {
  const char* name;
  V3 p0, q0, p1, q1;
};

double ulp_tol(const SegmentCase& c) {
  return 4 * std::numeric_limits<double>::epsilon() *
         (c.p0.norm() + c.q0.norm() + c.p1.norm() + c.q1.norm());
}

std::vector<MethodResult> run_segment_case(const SegmentCase& c, double exact) {
  const std::vector<MethodResult> runs = segment_methods(c.p0, c.q0, c.p1, c.q1);
  for (const MethodResult& r : runs) {
    print_row(c.name, r, exact);
    expect_truth({c.p0, c.q0, 0.0}, {c.p1, c.q1, 0.0}, r, exact, kEps78);
  }
  return runs;
}

}  // namespace

TEST(FclCapsuleCases, SegmentSegmentBothZeroLength) {
  const V3 p0(0.25, 0.5, 1.0), p1(0.6, 1.0, -0.3);
  {  // Exactly zero length.
    const SegmentCase c{"BothZeroLength exactly zero", p0, p0, p1, p1};
    for (const MethodResult& r : run_segment_case(c, (p1 - p0).norm())) {
      SCOPED_TRACE(r.method);
      EXPECT_NEAR(r.r.distance * r.r.distance, (p1 - p0).squaredNorm(), ulp_tol(c));
      expect_point(r.r.p_WA, p0, posed(r) ? ulp_tol(c) : 0.0, "n0");
      expect_point(r.r.p_WB, p1, ulp_tol(c), "n1");
    }
  }
  // FCL treats segments shorter than eps^(7/8) as points and then returns exactly the distance
  // of p0 and p1; capstack returns the truly nearest pair (convention): asserted by the exact
  // reference, to a far tighter tolerance than FCL's. kFcl hands this separated pair to FCL and
  // so has FCL's convention (within eps78 of the truth, asserted by run_segment_case).
  {
    const double e = 0.99 * kEps78;
    const SegmentCase c{"BothZeroLength within eps78 (convention)", p0, p0 + V3(e, 0, 0), p1, p1 + V3(e, 0, 0)};
    const double exact = segment_distance_ref(c.p0, c.q0, c.p1, c.q1);
    for (const MethodResult& r : run_segment_case(c, exact)) {
      SCOPED_TRACE(r.method);
      if (r.method == "kFcl") {
        EXPECT_NEAR(r.r.distance, (p1 - p0).norm(), 4e-16);
      } else {
        EXPECT_NEAR(r.r.distance, exact, 4e-16);
      }
    }
  }
  {
    const double e = 1.5 * kEps78;
    const SegmentCase c{"BothZeroLength above eps78", p0, p0 + V3(e, 0, 0), p1, p1 + V3(0, e, 0)};
    const double exact = segment_distance_ref(c.p0, c.q0, c.p1, c.q1);
    for (const MethodResult& r : run_segment_case(c, exact)) {
      SCOPED_TRACE(r.method);
      EXPECT_NEAR(r.r.distance, exact, 4e-16);
    }
  }
}

TEST(FclCapsuleCases, SegmentSegmentOneZeroLength) {
  const V3 a(-1, -2, -3), b(1, 2, 3);
  const V3 perp(b.y() - a.y(), -(b.x() - a.x()), 0);  // (4, -2, 0): nearest the origin on [a, b]
  struct Expect {
    SegmentCase c;
    V3 n0, n1;
    double n_tol;  // FCL's tolerance on the interior point: eps78, else exact
  };
  const std::vector<Expect> cases{
      {{"OneZeroLength point nearest p1", 2 * a, 2 * a, a, b}, 2 * a, a, 0.0},
      {{"OneZeroLength point nearest q1", 2 * b, 2 * b, a, b}, 2 * b, b, 0.0},
      {{"OneZeroLength point nearest interior", perp, perp, a, b}, perp, V3::Zero(), kEps78},
      {{"OneZeroLength second point nearest p0", a, b, 2 * a, 2 * a}, a, 2 * a, 0.0},
      {{"OneZeroLength second point nearest q0", a, b, 2 * b, 2 * b}, b, 2 * b, 0.0},
      {{"OneZeroLength second point interior", a, b, perp, perp}, V3::Zero(), perp, kEps78},
  };
  for (const Expect& e : cases) {
    SCOPED_TRACE(e.c.name);
    const double exact = (e.n0 - e.n1).norm();
    for (const MethodResult& r : run_segment_case(e.c, exact)) {
      SCOPED_TRACE(r.method);
      EXPECT_NEAR(r.r.distance * r.r.distance, (e.n0 - e.n1).squaredNorm(), ulp_tol(e.c) * exact);
      expect_point(r.r.p_WA, e.n0, std::max(e.n_tol, ulp_tol(e.c)), "n0");
      expect_point(r.r.p_WB, e.n1, std::max(e.n_tol, ulp_tol(e.c)), "n1");
    }
  }
}

TEST(FclCapsuleCases, SegmentSegmentParallel) {
  const V3 dir = V3(1, 2, 3).normalized();
  const V3 perp = V3(dir.y(), -dir.x(), 0).normalized();
  // Non-unique nearest pairs: FCL asserts the distance and that n0 lies between the origin and
  // q0 on segment 0; so does this test (capstack picks the middle of the overlap).
  for (const double offset : {0.0, 0.5}) {
    const SegmentCase c{offset == 0 ? "Parallel co-linear overlapping" : "Parallel separated overlapping", -dir, dir,
                        offset * perp, 2 * dir + offset * perp};
    for (const MethodResult& r : run_segment_case(c, offset)) {
      SCOPED_TRACE(r.method);
      EXPECT_NEAR(r.r.distance * r.r.distance, offset * offset, kEps78);
      EXPECT_NEAR((r.r.p_WA - r.r.p_WB).norm(), offset, kEps78);
      EXPECT_NEAR(r.r.p_WA.norm(), dir.dot(r.r.p_WA), kEps78);
      EXPECT_LE(r.r.p_WA.norm(), dir.norm());
    }
  }
  // Unique nearest pairs.
  struct Expect {
    SegmentCase c;
    V3 n0, n1;
  };
  const std::vector<Expect> cases{
      {{"Parallel shared end point", -dir, dir, dir, 2 * dir}, dir, dir},
      {{"Parallel co-linear apart (q0, p1)", -dir, dir, 2 * dir, 3 * dir}, dir, 2 * dir},
      {{"Parallel apart (q0, p1)", -dir, dir, 2 * dir + perp, 3 * dir + perp}, dir, 2 * dir + perp},
      {{"Parallel co-linear apart (p0, q1)", -dir, dir, -3 * dir, -2 * dir}, -dir, -2 * dir},
      {{"Parallel apart (p0, q1)", -dir, dir, -3 * dir + perp, -2 * dir + perp}, -dir, -2 * dir + perp},
  };
  for (const Expect& e : cases) {
    SCOPED_TRACE(e.c.name);
    for (const MethodResult& r : run_segment_case(e.c, (e.n0 - e.n1).norm())) {
      SCOPED_TRACE(r.method);
      EXPECT_NEAR(r.r.distance * r.r.distance, (e.n0 - e.n1).squaredNorm(), kEps78);
      expect_point(r.r.p_WA, e.n0, ulp_tol(e.c), "n0");
      expect_point(r.r.p_WB, e.n1, ulp_tol(e.c), "n1");
    }
  }
}

TEST(FclCapsuleCases, SegmentSegmentNominal) {
  const V3 dir_a = V3(1, 2, 3).normalized();
  const V3 dir_b = V3(-2, 1, -0.5).normalized();
  const V3 perp = dir_a.cross(dir_b).normalized();
  const V3 x = V3(-0.5, 1.25, 0.75);  // where the segments intersect
  const V3 p0 = x + dir_a, q0 = x - 2 * dir_a, p1 = x + dir_b, q1 = x - 2.5 * dir_b;
  struct Expect {
    SegmentCase c;
    double s, t;
    V3 n0, n1;
  };
  std::vector<Expect> cases{
      {{"Nominal intersecting", p0, q0, p1, q1}, 1 / 3.0, 1 / 3.5, x, x},
      {{"Nominal interior-interior", p0, q0, p1 + 1.25 * perp, q1 + 1.25 * perp}, 1 / 3.0, 1 / 3.5, x,
       x + 1.25 * perp},
  };
  // An end point of A nearest the interior of B (slid off the p0 / q0 end), and swapped.
  for (const V3& end : {p0, q0}) {
    const V3 off = 1.1 * (end - x);
    const V3 b0 = p1 + off, b1 = q1 + off;
    const double u = (b1 - b0).dot(end - b0) / (b1 - b0).squaredNorm();
    const V3 n1 = b0 + u * (b1 - b0);
    const double s = end == p0 ? 0.0 : 1.0;
    cases.push_back({{end == p0 ? "Nominal p0 vs interior of B" : "Nominal q0 vs interior of B", p0, q0, b0, b1},
                     s, u, end, n1});
    cases.push_back({{end == p0 ? "Nominal interior of A vs p1 (swapped)" : "Nominal interior of A vs q1 (swapped)",
                      b0, b1, p0, q0},
                     u, s, n1, end});
  }
  // End point against end point (all four orderings).
  const V3 off = (p0 - x).cwiseProduct(V3(1.75, 1.5, 1.25));
  const V3 e1 = p0 + off, e2 = e1 + (off.dot(dir_b) > 0 ? dir_b : V3(-dir_b));
  cases.push_back({{"Nominal p0 vs p1", p0, q0, e1, e2}, 0, 0, p0, e1});
  cases.push_back({{"Nominal p0 vs q1", p0, q0, e2, e1}, 0, 1, p0, e1});
  cases.push_back({{"Nominal q0 vs p1", q0, p0, e1, e2}, 1, 0, p0, e1});
  cases.push_back({{"Nominal q0 vs q1", q0, p0, e2, e1}, 1, 1, p0, e1});
  for (const Expect& e : cases) {
    SCOPED_TRACE(e.c.name);
    for (const MethodResult& r : run_segment_case(e.c, (e.n0 - e.n1).norm())) {
      SCOPED_TRACE(r.method);
      EXPECT_NEAR(r.r.distance * r.r.distance, (e.n0 - e.n1).squaredNorm(), kEps78);
      EXPECT_NEAR(r.r.s, e.s, kEps78);
      EXPECT_NEAR(r.r.t, e.t, kEps78);
      expect_point(r.r.p_WA, e.n0, kEps78, "n0");
      expect_point(r.r.p_WB, e.n1, kEps78, "n1");
    }
  }
}

// ---------------------------------------------------------------------------------------------
// test_fcl_capsule_capsule.cpp, CapsuleCapsuleSegmentTest (double): capsules of radius 1.5,
// length 2.5 (C1) and radius 2, length 3 (C2) in a test frame T, evaluated in a frame F with an
// arbitrary X_FT; tolerance eps78 on the distance and on the witness points.

namespace {

Iso fcl_X_FT() {
  Iso X = Iso::Identity();
  X.translation() = V3(10.5, 12.75, -2.5);
  X.linear() = Eigen::AngleAxisd(kPi / 7, V3(1, 2, 3).normalized()).toRotationMatrix();
  return X;
}

const cg::Capsule kC1{1.5, 2.5};
const cg::Capsule kC2{2.0, 3.0};

struct CapsulePairCase {
  Iso X_FC1, X_FC2;
};

CapsulePairCase t_configuration(double distance) {
  const Iso X_FT = fcl_X_FT();
  Iso X_TC2(Eigen::AngleAxisd(kPi / 2, V3::UnitY()));
  X_TC2.translation() = V3(0, 0, kC1.length / 2 + kC1.radius + kC2.radius + distance);
  return {X_FT, X_FT * X_TC2};
}

}  // namespace

TEST(FclCapsuleCases, CapsuleCapsuleSeparatedAndIntersecting) {
  const Iso X_FT = fcl_X_FT();
  for (const double distance : {0.25, -0.25}) {
    const char* name = distance > 0 ? "CapsuleCapsule NominalSeparated" : "CapsuleCapsule NominalIntersecting";
    SCOPED_TRACE(name);
    const CapsulePairCase c = t_configuration(distance);
    const cg::CapsuleSegment A = world_capsule(kC1, c.X_FC1), B = world_capsule(kC2, c.X_FC2);
    const V3 p_TW1(0, 0, kC1.length / 2 + kC1.radius);
    const V3 expected_A = X_FT * p_TW1, expected_B = X_FT * (p_TW1 + V3(0, 0, distance));
    for (const MethodResult& r : capsule_methods(A, B, kC2, c.X_FC2)) {
      print_row(name, r, distance);
      expect_truth(A, B, r, distance, kEps78);
      expect_point(r.r.p_WA, expected_A, kEps78, "p_FW1");
      expect_point(r.r.p_WB, expected_B, kEps78, "p_FW2");
    }
  }
}

TEST(FclCapsuleCases, CapsuleCapsuleCentreLinesCross) {
  // C2 crosses C1's centre line halfway up its upper half: distance -(r1 + r2). The witness
  // points lie on the line through the crossing point along +-Ty. FCL picks p_TW1 = (0, r1,
  // lz1/4); capstack's fallback normal with no hint is the other sign of dA x dB (convention):
  // without a hint the geometric truth is asserted, with the hint -Ty FCL's points exactly.
  const Iso X_FT = fcl_X_FT();
  Iso X_TC2(Eigen::AngleAxisd(kPi / 2, V3::UnitY()));
  X_TC2.translation() = V3(0, 0, kC1.length / 4);
  const Iso X_FC2 = X_FT * X_TC2;
  const cg::CapsuleSegment A = world_capsule(kC1, X_FT), B = world_capsule(kC2, X_FC2);
  const double expected = -(kC1.radius + kC2.radius);
  const V3 expected_A = X_FT * V3(0, kC1.radius, kC1.length / 4);
  const V3 expected_B = X_FT * V3(0, -kC2.radius, kC1.length / 4);
  for (const bool hint : {false, true}) {
    const V3 h = hint ? V3(X_FT.linear() * V3(0, -1, 0)) : V3::Zero();
    for (const MethodResult& r : capsule_methods(A, B, kC2, X_FC2, h)) {
      SCOPED_TRACE(hint ? "hint -Ty" : "no hint");
      print_row(hint ? "CapsuleCapsule SingleOverlap, hint -Ty" : "CapsuleCapsule SingleOverlap (convention)", r,
                expected);
      expect_truth(A, B, r, expected, kEps78);
      const V3 pA_T = X_FT.inverse() * r.r.p_WA, pB_T = X_FT.inverse() * r.r.p_WB;
      expect_point(V3(pA_T.x(), std::abs(pA_T.y()), pA_T.z()), X_FT.inverse() * expected_A, kEps78, "p_TW1 (+-Ty)");
      expect_point(V3(pB_T.x(), -std::abs(pB_T.y()), pB_T.z()), X_FT.inverse() * expected_B, kEps78, "p_TW2 (+-Ty)");
      EXPECT_LT(pA_T.y() * pB_T.y(), 0.0);
      if (hint) {
        expect_point(r.r.p_WA, expected_A, kEps78, "p_FW1");
        expect_point(r.r.p_WB, expected_B, kEps78, "p_FW2");
      }
    }
  }
}

TEST(FclCapsuleCases, CapsuleCapsuleCentreLinesOverlap) {
  // C2 on C1's axis, its lower end at C1's centre: the centre lines overlap on Tz in [0, lz1/2]
  // and every pair along that interval is a valid witness. FCL picks the end z = lz1/2 and the
  // Tx direction (convention). capstack: asserted are the distance, the points on the surfaces
  // and in the overlap, the normal perpendicular to the axis and on the hint's side. In F the
  // rotated directions are not exactly parallel (rounding), so the witness is where the lines
  // cross, inside the overlap; in T (exactly parallel) it is the middle of the overlap, along the
  // hint (-Tx: FCL's direction).
  Iso X_TC2 = Iso::Identity();
  X_TC2.translation() = V3(0, 0, kC2.length / 2);
  const double expected = -(kC1.radius + kC2.radius);
  for (const bool in_f : {true, false}) {
    const Iso X_FT = in_f ? fcl_X_FT() : Iso::Identity();
    const Iso X_FC2 = X_FT * X_TC2;
    const cg::CapsuleSegment A = world_capsule(kC1, X_FT), B = world_capsule(kC2, X_FC2);
    for (const bool hint : {false, true}) {
      const V3 h = hint ? V3(X_FT.linear() * V3(-1, 0, 0)) : V3::Zero();
      for (const MethodResult& r : capsule_methods(A, B, kC2, X_FC2, h)) {
        SCOPED_TRACE(std::string(in_f ? "frame F" : "frame T") + (hint ? ", hint -Tx" : ", no hint"));
        print_row(in_f ? (hint ? "CapsuleCapsule MultipleOverlap F, hint -Tx" : "CapsuleCapsule MultipleOverlap F")
                       : (hint ? "CapsuleCapsule MultipleOverlap T, hint -Tx" : "CapsuleCapsule MultipleOverlap T"),
                  r, expected);
        expect_truth(A, B, r, expected, kEps78);
        const V3 pA_T = X_FT.inverse() * r.r.p_WA, pB_T = X_FT.inverse() * r.r.p_WB;
        EXPECT_NEAR((X_FT.linear().transpose() * r.r.nhat_BA_W).z(), 0.0, kEps78);
        EXPECT_GE(pA_T.z(), -kEps78);
        EXPECT_LE(pA_T.z(), kC1.length / 2 + kEps78);
        EXPECT_NEAR(pA_T.z(), pB_T.z(), kEps78);
        if (hint) {
          EXPECT_GT(r.r.nhat_BA_W.dot(h), 0.0);
        }
        if (hint && !in_f) {
          expect_point(pA_T, V3(kC1.radius, 0, kC1.length / 4), kEps78, "p_TW1");
          expect_point(pB_T, V3(-kC2.radius, 0, kC1.length / 4), kEps78, "p_TW2");
        }
      }
    }
  }
}

TEST(FclCapsuleCases, CapsuleCapsuleEarlierFclVersions) {
  // test_fcl_capsule_capsule.cpp before FCL 0.7 (GJKSolver_indep): two capsules of radius 5,
  // length 10; FCL's tolerances 0.001 and 0.01. transformZ2 (B horizontal at z = 25.1) expected
  // 5.1 there, which is not the geometry: A's top is at z = 5 and B's centre line at z = 25.1,
  // so the distance is 20.1 - 10 = 10.1 (FCL 0.7 dropped the case; its kFcl answer is 10.1).
  struct Case {
    const char* name;
    Iso X_2;
    double expected, tol;
  };
  Iso z2(Eigen::AngleAxisd(kPi / 2, V3::UnitY()));
  z2.translation() = V3(0, 0, 25.1);
  const std::vector<Case> cases{
      {"CapsuleCapsule origin (20.1, 0, 0)", Iso(Eigen::Translation3d(20.1, 0, 0)), 10.1, 1e-3},
      {"CapsuleCapsule transformXY (20, 20, 0)", Iso(Eigen::Translation3d(20, 20, 0)), std::sqrt(800.0) - 10, 1e-2},
      {"CapsuleCapsule transformZ (0, 0, 20.1)", Iso(Eigen::Translation3d(0, 0, 20.1)), 0.1, 1e-3},
      {"CapsuleCapsule transformZ2 rotated (truth, not FCL<0.7)", z2, 10.1, 1e-3},
  };
  const cg::Capsule c{5, 10};
  for (const Case& k : cases) {
    SCOPED_TRACE(k.name);
    const cg::CapsuleSegment A = world_capsule(c, Iso::Identity()), B = world_capsule(c, k.X_2);
    for (const MethodResult& r : capsule_methods(A, B, c, k.X_2)) {
      print_row(k.name, r, k.expected);
      expect_truth(A, B, r, k.expected, k.tol);
      EXPECT_NEAR(r.r.distance, k.expected, 1e-13);  // exact to rounding
    }
  }
}

// ---------------------------------------------------------------------------------------------
// test_fcl_sphere_capsule.cpp: sphere of radius 50 (FCL's object 1, here B) and capsule of
// radius 50, length 200 (here A: capstack's first argument is the capsule). FCL's normal points
// from the sphere to the capsule, i.e. capstack's nhat_BA_W; its contact point is the sphere's
// deepest point, i.e. p_WB.

TEST(FclCapsuleCases, SphereCapsule) {
  struct Case {
    const char* name;
    V3 sphere;
    Iso X_capsule;
    double expected;
    double tol;       // FCL: exact (==) or collision_tolerance 1e-6
    bool check_contact;
    V3 contact;       // FCL's contact point (penetration cases)
  };
  const Iso rx(Eigen::AngleAxisd(kPi / 2, V3::UnitX()));
  auto at = [](const Iso& R, const V3& t) {
    Iso X = R;
    X.translation() = t;
    return X;
  };
  const std::vector<Case> cases{
      {"SphereCapsule separated_z", V3(0, 0, -50), at(Iso::Identity(), V3(0, 0, 200)), 50, 1e-12, false, V3::Zero()},
      {"SphereCapsule separated_z_negative", V3(0, 0, 50), at(Iso::Identity(), V3(0, 0, -200)), 50, 1e-12, false, V3::Zero()},
      {"SphereCapsule separated_x", V3(0, 0, -50), at(Iso::Identity(), V3(150, 0, 0)), 50, 1e-12, false, V3::Zero()},
      {"SphereCapsule separated_capsule_rotated", V3(0, 0, -50), at(rx, V3(150, 0, 0)),
       std::sqrt(150.0 * 150.0 + 50.0 * 50.0) - 100, 1e-12, false, V3::Zero()},
      {"SphereCapsule penetration_z", V3(0, 0, -50), at(Iso::Identity(), V3(0, 0, 125)), -25, 0.0, true, V3(0, 0, 0)},
      {"SphereCapsule penetration_z_rotated", V3(0, 0, 0), at(rx, V3(0, 50, 75)), -25, 1e-6, true, V3(0, 0, 50)},
      {"SphereCapsule Distance_test_collision", V3(0, 0, -50), at(Iso::Identity(), V3(0, 0, 100)), -50, 1e-12, false,
       V3::Zero()},
      {"SphereCapsule Distance_test_separated", V3(0, 0, -50), at(Iso::Identity(), V3(0, 0, 175)), 25, 0.0, false,
       V3::Zero()},
  };
  const cg::Capsule cap{50, 200};
  const cg::Sphere sphere{50};
  for (const Case& k : cases) {
    SCOPED_TRACE(k.name);
    const cg::CapsuleSegment A = world_capsule(cap, k.X_capsule), B{k.sphere, k.sphere, sphere.radius};
    for (const MethodResult& r : capsule_methods(A, B, sphere, Iso(Eigen::Translation3d(k.sphere)))) {
      print_row(k.name, r, k.expected);
      expect_truth(A, B, r, k.expected, std::max(k.tol, 1e-12));
      EXPECT_NEAR(r.r.distance, k.expected, k.tol) << r.method;
      EXPECT_EQ(r.r.distance > 0, k.expected > 0) << r.method;  // FCL: intersecting / separated
      if (k.check_contact) {
        EXPECT_TRUE(V3(0, 0, 1).isApprox(r.r.nhat_BA_W)) << r.method;
        if (k.contact.isZero()) {
          EXPECT_TRUE(r.r.p_WB.isZero()) << r.method << ": " << r.r.p_WB.transpose();
        } else {
          EXPECT_TRUE(k.contact.isApprox(r.r.p_WB, 1e-6)) << r.method << ": " << r.r.p_WB.transpose();
        }
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
// test_fcl_capsule_box_1.cpp and _2.cpp: capsule of radius 2, length 4 (A) against the box
// 1 x 2 x 4 at the origin; FCL's tolerance 1e-4 (INDEP; 4e-4 for libccd in box_1) on the
// distance and on the witness point coordinates it checks. Methods: kPreferAnalytic, kFcl, and
// the plain FCL query fcl_distance() for comparison.

TEST(FclCapsuleCases, CapsuleBox) {
  constexpr double kTol = 1e-4;
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();  // coordinate FCL does not check
  const Eigen::Quaterniond ry(std::sqrt(2.0) / 2, 0, std::sqrt(2.0) / 2, 0);
  auto at = [&](const V3& t, bool rotated) {
    Iso X = Iso::Identity();
    if (rotated) X.linear() = ry.toRotationMatrix();
    X.translation() = t;
    return X;
  };
  struct Case {
    const char* name;
    Iso X_WC;
    double expected;
    V3 o1, o2;
  };
  const std::vector<Case> cases{
      {"CapsuleBox box_1 at (3, 0, 0)", at(V3(3, 0, 0), false), 0.5, V3(1, 0, kNaN), V3(0.5, 0, kNaN)},
      {"CapsuleBox box_1 at (0, 0, 8)", at(V3(0, 0, 8), false), 2.0, V3(0, 0, 4), V3(0, 0, 2)},
      {"CapsuleBox box_1 at (-10, 0, 0) rotated", at(V3(-10, 0, 0), true), 5.5, V3(-6, 0, 0), V3(-0.5, 0, 0)},
      {"CapsuleBox box_2 at (-10, 0.8, 1.5) rotated", at(V3(-10, 0.8, 1.5), true), 5.5, V3(-6, 0.8, 1.5),
       V3(-0.5, 0.8, 1.5)},
  };
  const cg::Capsule cap{2, 4};
  const cg::Box box{V3(1, 2, 4)};
  cg::CapsuleShapeDistance q;
  for (const Case& k : cases) {
    SCOPED_TRACE(k.name);
    // Both directions of the centre segment: the result must not depend on it.
    const cg::CapsuleSegment up = world_capsule(cap, k.X_WC);
    for (const cg::CapsuleSegment& A : {up, cg::CapsuleSegment{up.p1, up.p0, up.radius}}) {
      std::vector<MethodResult> runs{
          {"kPreferAnalytic", q.compute(A, box, Iso::Identity(), cg::ShapeDistanceMethod::kPreferAnalytic)},
          {"kFcl", q.compute(A, box, Iso::Identity(), cg::ShapeDistanceMethod::kFcl)}};
      cg::SignedDistancePair plain;
      ASSERT_TRUE(q.fcl_distance(A, box, Iso::Identity(), plain));
      runs.push_back({"fcl_distance", plain});
      for (const MethodResult& r : runs) {
        SCOPED_TRACE(r.method);
        print_row(k.name, r, k.expected);
        EXPECT_NEAR(r.r.distance, k.expected, kTol);
        for (int i = 0; i < 3; ++i) {
          if (!std::isnan(k.o1[i])) {
            EXPECT_NEAR(r.r.p_WA[i], k.o1[i], kTol) << "o1[" << i << "]";
          }
          if (!std::isnan(k.o2[i])) {
            EXPECT_NEAR(r.r.p_WB[i], k.o2[i], kTol) << "o2[" << i << "]";
          }
        }
        // Geometric truth: on the capsule, on the box's surface, separation = distance.
        EXPECT_NEAR(point_segment(r.r.p_WA, A.p0, A.p1), A.radius, kTol);
        EXPECT_NEAR((r.r.p_WB.cwiseAbs() - box.size / 2).maxCoeff(), 0.0, kTol);
        EXPECT_LE(((r.r.p_WB.cwiseAbs() - box.size / 2).array()).maxCoeff(), kTol);
        EXPECT_NEAR((r.r.p_WA - r.r.p_WB).norm(), r.r.distance, kTol);
        if (r.method != "fcl_distance") {
          // kPreferAnalytic is exact; kFcl is FCL's GJK, accepted within 1e-9 of the
          // configuration's size (here < 20 m) of the exact distance.
          EXPECT_NEAR(r.r.distance, k.expected, r.method == "kFcl" ? 2e-8 : 1e-12);
          EXPECT_LE((r.r.p_WA - r.r.p_WB - r.r.distance * r.r.nhat_BA_W).norm(), 1e-12);
        }
      }
    }
  }
}
