#include "capstack/geometry/shape_distance.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/capsule.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/distance.h>
#include <limits>
#include <type_traits>
#include <variant>

namespace capstack::geometry {
namespace {

// GJK termination tolerance requested from FCL (m); FCL's default is 1e-6.
constexpr double kFclDistanceTolerance = 1e-9;
// GJK tolerance for capsule vs box (FCL's INDEP GJK): its error follows this (max 8.6e-9 m at
// 1e-9, 4.1e-10 m at 1e-12 on 18k random pairs, metre-sized), and from ~1e-14 on it fails to
// converge on some pairs (errors of metres).
constexpr double kFclBoxGjkTolerance = 1e-12;
// kFcl capsule-box: FCL's distance is used only if it agrees with the exact segment-box distance
// to this fraction of the configuration's size, in both directions (an overestimate is the
// unsafe one for collision avoidance).
constexpr double kFclBoxAgreement = 1e-9;
// Directions whose sine to a face is below this count as "parallel to it" when choosing the
// deepest point of a segment (the midpoint of the candidates is taken then).
constexpr double kFlatSine = 1e-9;

double project_param(const Eigen::Vector3d& p, const Eigen::Vector3d& p0,
                     const Eigen::Vector3d& p1) {
  const Eigen::Vector3d d = p1 - p0;
  const double dd = d.squaredNorm();
  if (dd <= detail::kMinSquaredLength) return 0.0;
  return detail::clamp01((p - p0).dot(d) / dd);
}

// Pose of an fcl::Capsule (centred, along local z) that has the segment [p0, p1] as centre line.
Eigen::Isometry3d capsule_pose(const CapsuleSegment& c, double& length) {
  const Eigen::Vector3d d = c.p1 - c.p0;
  length = d.norm();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = 0.5 * (c.p0 + c.p1);
  if (length > 0.0) {
    X.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), d / length)
                     .toRotationMatrix();
  }
  return X;
}

CapsuleSegment capsule_in_world(const Capsule& c, const Eigen::Isometry3d& X_WS) {
  return {X_WS * Eigen::Vector3d(0.0, 0.0, -0.5 * c.length),
          X_WS * Eigen::Vector3d(0.0, 0.0, 0.5 * c.length), c.radius};
}

// Separating-axis test of segment [P, Q] against the box [-half, half], all in box frame S.
// gap: largest separation over the candidate axes (> 0: separated, and then a lower bound on
// the distance; <= 0: intersecting, and -gap is the exact penetration depth). axis: unit
// direction from the box towards the segment along which `gap` is measured.
struct AxisGap {
  double gap = -std::numeric_limits<double>::infinity();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
};

struct SegmentBoxAxes {
  AxisGap best;
  AxisGap candidates[12];  // both signs of each axis
  int count = 0;
};

SegmentBoxAxes segment_box_axes(const Eigen::Vector3d& P, const Eigen::Vector3d& Q,
                                const Eigen::Vector3d& half) {
  SegmentBoxAxes out;
  const Eigen::Vector3d d = Q - P;
  auto test = [&](const Eigen::Vector3d& raw) {
    const double norm = raw.norm();
    if (!(norm > 0.0)) return;
    const Eigen::Vector3d u = raw / norm;
    const double hb = half.dot(u.cwiseAbs());
    const double pu = P.dot(u);
    const double qu = Q.dot(u);
    const double gap_pos = std::min(pu, qu) - hb;   // segment beyond the +u side
    const double gap_neg = -hb - std::max(pu, qu);  // segment beyond the -u side
    const AxisGap pos{gap_pos, u};
    const AxisGap neg{gap_neg, -u};
    out.candidates[out.count++] = pos;
    out.candidates[out.count++] = neg;
    if (pos.gap > out.best.gap) out.best = pos;
    if (neg.gap > out.best.gap) out.best = neg;
  };
  for (int i = 0; i < 3; ++i) test(Eigen::Vector3d::Unit(i));
  // e_i x d, written out so the components are exact.
  test(Eigen::Vector3d(0.0, -d.z(), d.y()));
  test(Eigen::Vector3d(d.z(), 0.0, -d.x()));
  test(Eigen::Vector3d(-d.y(), d.x(), 0.0));
  return out;
}

// Parameter of the point of P + s d, s in [lo, hi], that is deepest along -n (ties: midpoint).
double deepest_param(const Eigen::Vector3d& d, const Eigen::Vector3d& n, double lo, double hi) {
  const double dn = d.dot(n);
  const double flat = kFlatSine * d.norm();
  if (dn > flat) return lo;
  if (dn < -flat) return hi;
  return 0.5 * (lo + hi);
}

// Parameter range of the part of P + s d, s in [0, 1], inside the box [-half, half]; the whole
// segment if that part is empty (only possible through rounding when called on an
// intersecting pair).
void clip_to_box(const Eigen::Vector3d& P, const Eigen::Vector3d& d, const Eigen::Vector3d& half,
                 double& lo, double& hi) {
  double a = 0.0;
  double b = 1.0;
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0) {
      if (std::abs(P[i]) > half[i]) a = 2.0;  // empty
      continue;
    }
    double t0 = (-half[i] - P[i]) / d[i];
    double t1 = (half[i] - P[i]) / d[i];
    if (t0 > t1) std::swap(t0, t1);
    a = std::max(a, t0);
    b = std::min(b, t1);
  }
  if (a <= b) {
    lo = a;
    hi = b;
  } else {
    lo = 0.0;
    hi = 1.0;
  }
}

// Closest point of segment P + s d (s in [0, 1]) to the box [-half, half], box frame, for a
// segment outside the box: the squared distance is convex and piecewise quadratic in s, with
// breakpoints where the segment crosses a slab plane. Minimising each piece exactly and taking the
// smallest is exact and allocation-free (FCL's GJK allocates on every query).
struct SegmentBoxClosest {
  double s = 0.0;
  Eigen::Vector3d p_box = Eigen::Vector3d::Zero();
  double distance = 0.0;
};

SegmentBoxClosest segment_box_closest(const Eigen::Vector3d& P, const Eigen::Vector3d& d, const Eigen::Vector3d& half) {
  double breaks[8];
  int n = 0;
  breaks[n++] = 0.0;
  breaks[n++] = 1.0;
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0.0) continue;
    for (const double plane : {-half[k], half[k]}) {
      const double t = (plane - P[k]) / d[k];
      if (t > 0.0 && t < 1.0) breaks[n++] = t;
    }
  }
  for (int i = 1; i < n; ++i)  // insertion sort of at most 8 values
    for (int j = i; j > 0 && breaks[j] < breaks[j - 1]; --j) std::swap(breaks[j], breaks[j - 1]);
  auto sq = [&](double s) {
    double f = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double c = P[k] + s * d[k];
      const double e = c > half[k] ? c - half[k] : (c < -half[k] ? c + half[k] : 0.0);
      f += e * e;
    }
    return f;
  };
  SegmentBoxClosest best;
  double best_f = std::numeric_limits<double>::infinity();
  for (int i = 0; i + 1 < n; ++i) {
    const double a = breaks[i], b = breaks[i + 1];
    const double m = 0.5 * (a + b);
    // On this piece each axis is below, inside or above its slab: f = A s² + B s + C.
    double A = 0.0, B = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double c = P[k] + m * d[k];
      if (c > half[k] || c < -half[k]) {
        const double off = P[k] - (c > half[k] ? half[k] : -half[k]);
        A += d[k] * d[k];
        B += 2.0 * d[k] * off;
      }
    }
    double s = A > 0.0 ? std::clamp(-B / (2.0 * A), a, b) : a;
    for (const double cand : {s, a, b}) {
      const double f = sq(cand);
      if (f < best_f) {
        best_f = f;
        best.s = cand;
      }
    }
  }
  const Eigen::Vector3d c = P + best.s * d;
  best.p_box = c.cwiseMax(-half).cwiseMin(half);
  best.distance = std::sqrt(best_f);
  return best;
}

}  // namespace

struct CapsuleShapeDistance::Impl {
  fcl::Capsuled capsule_a{0.0, 0.0};
  fcl::Sphered sphere_b{0.0};
  fcl::Boxd box_b{0.0, 0.0, 0.0};
  fcl::Capsuled capsule_b{0.0, 0.0};
  // Sphere/capsule B: FCL's analytic sphere-capsule and capsule-capsule routines (any solver).
  fcl::DistanceRequestd request{true, false, 0.0, 0.0, kFclDistanceTolerance, fcl::GST_LIBCCD};
  // Box B: the full-radius capsule with FCL's own (INDEP) GJK. libccd's GJK stops early when
  // the capsule's segment is parallel to a box face (on a bare segment: up to metres too far; on
  // the full capsule: up to 2e-5 m on the same 18k random pairs).
  fcl::DistanceRequestd box_request{true, false, 0.0, 0.0, kFclBoxGjkTolerance, fcl::GST_INDEP};
  fcl::DistanceResultd result;

  // fcl::distance; false if FCL reports contact or throws. Points in W.
  bool run(const fcl::CollisionGeometryd& a, const Eigen::Isometry3d& X_WA,
           const fcl::CollisionGeometryd& b, const Eigen::Isometry3d& X_WB, double& distance,
           Eigen::Vector3d& p_WA, Eigen::Vector3d& p_WB) {
    result.clear();  // results accumulate (min over calls) unless cleared
    try {
      fcl::distance(&a, X_WA, &b, X_WB, &b == &box_b ? box_request : request, result);
    } catch (const std::exception&) {
      return false;
    }
    distance = result.min_distance;
    p_WA = result.nearest_points[0];
    p_WB = result.nearest_points[1];
    return distance > 0.0 && std::isfinite(distance);
  }

  // Sets geometry B for a shape at X_WS and returns it.
  const fcl::CollisionGeometryd& shape_b(const Shape& shape) {
    return std::visit(
        [this](const auto& s) -> const fcl::CollisionGeometryd& {
          using T = std::decay_t<decltype(s)>;
          if constexpr (std::is_same_v<T, Sphere>) {
            sphere_b.radius = s.radius;
            sphere_b.computeLocalAABB();
            return sphere_b;
          } else if constexpr (std::is_same_v<T, Box>) {
            box_b.side = s.size;
            box_b.computeLocalAABB();
            return box_b;
          } else {
            capsule_b.radius = s.radius;
            capsule_b.lz = s.length;
            capsule_b.computeLocalAABB();
            return capsule_b;
          }
        },
        shape);
  }

  SignedDistancePair box_distance(const CapsuleSegment& A, const Box& box,
                                  const Eigen::Isometry3d& X_WS, const Eigen::Vector3d& hint_W,
                                  bool use_fcl);
};

SignedDistancePair CapsuleShapeDistance::Impl::box_distance(const CapsuleSegment& A,
                                                            const Box& box,
                                                            const Eigen::Isometry3d& X_WS,
                                                            const Eigen::Vector3d& hint_W,
                                                            bool use_fcl) {
  const Eigen::Isometry3d X_SW = X_WS.inverse();
  const Eigen::Vector3d P = X_SW * A.p0;
  const Eigen::Vector3d Q = X_SW * A.p1;
  const Eigen::Vector3d d = Q - P;
  const Eigen::Vector3d half = 0.5 * box.size;
  const Eigen::Matrix3d& R_WS = X_WS.linear();
  const SegmentBoxAxes axes = segment_box_axes(P, Q, half);
  const double scale = P.norm() + d.norm() + half.norm();

  SignedDistancePair out;
  out.t = 0.0;
  // Witness points for a result along a separating/penetration axis (box frame normal g.axis,
  // from the box towards the segment). The box's supporting feature along the axis is a face
  // (two zero components) or an edge (one: the cross-product axes).
  auto from_axis = [&](const AxisGap& g, bool inside) {
    const Eigen::Vector3d& n = g.axis;
    int free_axis = -1;
    int zeros = 0;
    for (int m = 0; m < 3; ++m) {
      if (std::abs(n[m]) <= 1e-12) {
        ++zeros;
        free_axis = m;
      }
    }
    double s = 0.0;
    Eigen::Vector3d pB_S;
    if (zeros == 1) {
      // Edge: closest points between the segment and that box edge.
      Eigen::Vector3d e0;
      for (int m = 0; m < 3; ++m) e0[m] = n[m] > 0.0 ? half[m] : -half[m];
      e0[free_axis] = -half[free_axis];
      Eigen::Vector3d e1 = e0;
      e1[free_axis] = half[free_axis];
      const SegmentClosestPoints c =
          closest_points_segment_segment(P.data(), Q.data(), e0.data(), e1.data());
      s = c.s;
      pB_S = e0 + c.t * (e1 - e0);
    } else {
      // Face: the segment's deepest point along -n (inside the box if penetrating), moved onto
      // the face plane.
      double lo = 0.0;
      double hi = 1.0;
      if (inside) clip_to_box(P, d, half, lo, hi);
      s = deepest_param(d, n, lo, hi);
      pB_S = P + s * d - g.gap * n;
    }
    const Eigen::Vector3d n_W = R_WS * n;
    out.s = s;
    out.nhat_BA_W = n_W;
    out.distance = g.gap - A.radius;
    out.p_WA = X_WS * (P + s * d) - A.radius * n_W;
    out.p_WB = X_WS * pB_S;
  };

  if (axes.best.gap <= 0.0) {
    // Intersecting: exact depth. Among (near-)tied axes prefer the hint's direction.
    AxisGap chosen = axes.best;
    bool tie = false;
    const double tie_tol = 1e-12 * scale;
    const Eigen::Vector3d hint_S = R_WS.transpose() * hint_W;
    for (int k = 0; k < axes.count; ++k) {
      const AxisGap& c = axes.candidates[k];
      if (c.gap < axes.best.gap - tie_tol || c.axis.isApprox(axes.best.axis, 1e-12)) continue;
      tie = true;
      if (c.axis.dot(hint_S) > chosen.axis.dot(hint_S)) chosen = c;
    }
    from_axis(chosen, true);
    out.normal_well_defined = !tie;
    return out;
  }

  const SegmentBoxClosest exact = segment_box_closest(P, d, half);
  if (use_fcl) {
    double length = 0.0;
    const Eigen::Isometry3d X_WA = capsule_pose(A, length);
    capsule_a.radius = A.radius;
    capsule_a.lz = length;
    capsule_a.computeLocalAABB();
    box_b.side = box.size;
    box_b.computeLocalAABB();
    double fcl_d = 0.0;
    Eigen::Vector3d pA;
    Eigen::Vector3d pB;
    if (run(capsule_a, X_WA, box_b, X_WS, fcl_d, pA, pB)) {
      // Re-measured from FCL's witness points, so that p_WA - p_WB = d n holds exactly; used
      // only if it agrees with the exact distance from above and from below.
      const Eigen::Vector3d v = pA - pB;
      const double dist = v.norm();
      if (std::abs(dist - (exact.distance - A.radius)) <= kFclBoxAgreement * scale &&
          dist > kNormalTolerance * scale) {
        out.nhat_BA_W = v / dist;
        out.normal_well_defined = true;
        out.distance = dist;
        out.s = project_param(pA + A.radius * out.nhat_BA_W, A.p0, A.p1);
        out.p_WA = pA;
        out.p_WB = pB;
        return out;
      }
    }
    // FCL reports contact (the capsule, not its segment, reaches into the box) or disagrees.
  }

  if (!(exact.distance > kNormalTolerance * scale)) {
    from_axis(axes.best, false);
    out.normal_well_defined = true;
    return out;
  }
  const Eigen::Vector3d n_S = (P + exact.s * d - exact.p_box) / exact.distance;
  out.nhat_BA_W = R_WS * n_S;
  out.normal_well_defined = true;
  out.distance = exact.distance - A.radius;
  out.s = exact.s;
  out.p_WA = X_WS * (P + exact.s * d) - A.radius * out.nhat_BA_W;
  out.p_WB = X_WS * exact.p_box;
  return out;
}

CapsuleShapeDistance::CapsuleShapeDistance() : impl_(std::make_unique<Impl>()) {}
CapsuleShapeDistance::~CapsuleShapeDistance() = default;
CapsuleShapeDistance::CapsuleShapeDistance(CapsuleShapeDistance&&) noexcept = default;
CapsuleShapeDistance& CapsuleShapeDistance::operator=(CapsuleShapeDistance&&) noexcept = default;

bool CapsuleShapeDistance::fcl_distance(const CapsuleSegment& capsule_W, const Shape& shape,
                                        const Eigen::Isometry3d& X_WS, SignedDistancePair& out) {
  double length = 0.0;
  const Eigen::Isometry3d X_WA = capsule_pose(capsule_W, length);
  impl_->capsule_a.radius = capsule_W.radius;
  impl_->capsule_a.lz = length;
  impl_->capsule_a.computeLocalAABB();
  const fcl::CollisionGeometryd& b = impl_->shape_b(shape);
  double d = 0.0;
  if (!impl_->run(impl_->capsule_a, X_WA, b, X_WS, d, out.p_WA, out.p_WB)) return false;
  out.distance = d;
  const Eigen::Vector3d v = out.p_WA - out.p_WB;
  const double vn = v.norm();
  out.normal_well_defined = vn > 0.0;
  out.nhat_BA_W = vn > 0.0 ? Eigen::Vector3d(v / vn) : Eigen::Vector3d::UnitZ();
  out.s = project_param(out.p_WA + capsule_W.radius * out.nhat_BA_W, capsule_W.p0, capsule_W.p1);
  out.t = 0.0;
  if (const auto* c = std::get_if<Capsule>(&shape)) {
    const CapsuleSegment B = capsule_in_world(*c, X_WS);
    out.t = project_param(out.p_WB - c->radius * out.nhat_BA_W, B.p0, B.p1);
  }
  return true;
}

SignedDistancePair CapsuleShapeDistance::compute(const CapsuleSegment& capsule_W,
                                                 const Shape& shape,
                                                 const Eigen::Isometry3d& X_WS,
                                                 ShapeDistanceMethod method,
                                                 const Eigen::Vector3d& nhat_hint_W) {
  if (const auto* box = std::get_if<Box>(&shape)) {
    return impl_->box_distance(capsule_W, *box, X_WS, nhat_hint_W, method == ShapeDistanceMethod::kFcl);
  }
  if (method == ShapeDistanceMethod::kFcl) {
    SignedDistancePair out;
    if (fcl_distance(capsule_W, shape, X_WS, out)) return out;
  }
  if (const auto* sphere = std::get_if<Sphere>(&shape)) {
    const Eigen::Vector3d c = X_WS.translation();
    return closest_points_capsule_capsule(capsule_W, {c, c, sphere->radius}, nhat_hint_W);
  }
  return closest_points_capsule_capsule(capsule_W, capsule_in_world(std::get<Capsule>(shape), X_WS),
                                        nhat_hint_W);
}

}  // namespace capstack::geometry
