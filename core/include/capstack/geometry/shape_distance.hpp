// Signed distance between a capsule (robot link) and the shape of an external object (sphere,
// box or capsule), backed by FCL 0.7 (fcl::distance: FCL's analytic sphere/capsule routines, its
// own GJK for boxes). FCL types stay in the implementation: this header needs neither FCL nor
// libccd.
//
// What is computed how, and why:
//  * Box: the capsule's centre segment S against the box B, then minus the radius, so the
//    capsule result is exact whenever the segment result is (capsule = S + ball(r)):
//      - S and B separated (found by a separating-axis test on the 6 candidate axes: the 3 box
//        face normals and box edge x segment direction): kPreferAnalytic minimises the convex,
//        piecewise-quadratic squared distance along S exactly, piece by piece between the slab
//        crossings (allocation-free: FCL's GJK allocates on every query, which the control tick
//        must not); kFcl asks fcl::distance (FCL's own GJK, GST_INDEP) for the full capsule
//        against the box and keeps its re-measured witness points only if that distance agrees
//        with the exact one to 1e-9 of the configuration's size, from above and below; else
//        (FCL reports contact because the capsule but not its segment reaches into the box, or
//        GJK stopped early) the exact result. libccd's GJK on a bare segment parallel to a box
//        face stops early: it overestimated FCL's own capsule-box cases by up to 0.33 m, the
//        unsafe direction for collision avoidance.
//      - S intersects B: penetration depth by the same separating-axis test, which is exact for
//        a segment against a box (those 6 axes are all face normals of the Minkowski difference).
//        FCL is not used here: its unsigned distance only reports "colliding" and its signed
//        distance paths are unreliable (libccd's EPA/MPR depth is inaccurate, the INDEP solver
//        asserts). Witness points: if the deepest axis is a face normal, p_WA = (point of S
//        inside B deepest along -n) - r n and p_WB = that point moved onto the face; if it is an
//        edge axis, the closest points of S and that box edge (p_WA shifted by -r n). In both
//        cases p_WB lies on the box and p_WA - p_WB = d n.
//  * Sphere / capsule: kPreferAnalytic uses the exact analytic capsule kernel
//    (capsule_distance.hpp; a sphere is a zero-length capsule), separated or not. kFcl asks
//    fcl::distance for separated pairs and falls back to the analytic kernel when FCL reports
//    contact or penetration (same reasons as above).
// Every result follows the capsule kernel's conventions: A = the capsule, B = the shape, signed
// distance, nhat_BA_W from B towards A (unit), p_WA - p_WB = distance * nhat_BA_W up to the
// accuracy below, s = parameter on the capsule's centre segment, t = parameter on B's centre
// segment (capsule/sphere B) or 0 (box).
// Accuracy (geometry_shape_test): analytic paths as the capsule kernel (~1e-15 m); box
// penetration depth exact (<= 1e-16 m vs a brute-force Minkowski-hull reference); box separated,
// both methods: <= 1e-9 m asserted against a brute-force reference. FCL capsule-capsule /
// capsule-sphere agree with the analytic kernel to ~1e-13 m on random separated pairs (FCL's own
// segment routine uses det = ac - b^2 and loses accuracy for nearly parallel capsules, one more
// reason kPreferAnalytic is the default). FCL 0.7's capsule test cases pass for every method
// (geometry_fcl_cases_test), up to these conventions, where the geometric truth is asserted:
//  * FCL treats a segment shorter than eps^(7/8) (~2e-14 m) as a point; capstack's kernels
//    return the truly nearest pair of any segment longer than zero. kFcl hands separated
//    capsule/sphere pairs to FCL and so has FCL's convention there (error <= ~eps^(7/8) m).
//  * Overlapping parallel centre lines: FCL's witness points are at an end of the overlap,
//    capstack's in its middle, or, when rounding leaves the directions not exactly parallel,
//    where the lines cross inside the overlap (all are nearest pairs).
//  * Centre lines that cross or overlap: the normal comes from the fallback rule
//    (capsule_distance.hpp); without a hint its sign may be the opposite of FCL's, a hint fixes
//    the sign (n . hint >= 0).
//  * Sphere B: FCL's contact point of a penetrating sphere-capsule pair is p_WB.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>

#include "capstack/geometry/capsule_distance.hpp"
#include "capstack/geometry/shapes.hpp"

namespace capstack::geometry {

enum class ShapeDistanceMethod {
  kPreferAnalytic,  // analytic kernels for every shape (the default; allocation-free)
  kFcl,             // fcl::distance for every separated pair (box: checked against the exact
                    // distance); analytic/axis test on contact
};

// Reusable query object: owns the FCL geometries (created once, resized in place per query, so
// queries do not allocate in this class; FCL's libccd path allocates internally). Not
// thread-safe: use one per thread. Movable, not copyable.
class CapsuleShapeDistance {
 public:
  CapsuleShapeDistance();
  ~CapsuleShapeDistance();
  CapsuleShapeDistance(CapsuleShapeDistance&&) noexcept;
  CapsuleShapeDistance& operator=(CapsuleShapeDistance&&) noexcept;
  CapsuleShapeDistance(const CapsuleShapeDistance&) = delete;
  CapsuleShapeDistance& operator=(const CapsuleShapeDistance&) = delete;

  // Signed distance from capsule A (given in W) to `shape` placed at X_WS.
  // Preconditions: finite inputs, non-negative dimensions, X_WS a rigid transform.
  // nhat_hint_W: optional (zero = none), used as in closest_points_capsule_capsule() when the
  // normal is not defined by the geometry (e.g. centre segments crossing).
  SignedDistancePair compute(const CapsuleSegment& capsule_W, const Shape& shape,
                             const Eigen::Isometry3d& X_WS,
                             ShapeDistanceMethod method = ShapeDistanceMethod::kPreferAnalytic,
                             const Eigen::Vector3d& nhat_hint_W = Eigen::Vector3d::Zero());

  // Plain fcl::distance of the full capsule against the shape (unsigned, nearest points on; the
  // solvers of kFcl, without its check against the exact distance).
  // Returns false when FCL reports contact/penetration (then `out` is unspecified). For tests
  // and comparisons; out.s/t are recovered by projecting the witness points.
  bool fcl_distance(const CapsuleSegment& capsule_W, const Shape& shape,
                    const Eigen::Isometry3d& X_WS, SignedDistancePair& out);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace capstack::geometry
