#pragma once
// The collision matrix: every robot capsule pair that can collide, plus robot capsule × external
// object pairs, each with its own parameters, evaluated lazily once per tick.
//
// Pairs on the same rigid body (links joined only by fixed joints), pairs on bodies joined by one
// movable joint, and the SRDF's disabled link pairs are left out at construction. Object pairs
// exist for every (capsule, object slot) from the start, so adding an object at run time changes
// which pairs are live but never allocates.
//
// Broad phase: every capsule (and object) has a bounding sphere, moved once per tick by update().
// A pair whose spheres are farther apart than its d_i cannot produce a constraint and is culled:
// candidates() sweeps all live pairs in one tight loop (a few ns per pair) and lists the others,
// which the tasks then evaluate lazily. A culled pair is never computed exactly; one within reach
// is computed by the same kernel whether the broad phase is on or off (bit-identical results).

#include "capstack/collision/link_capsules.hpp"
#include "capstack/collision/srdf.hpp"
#include "capstack/geometry/capsule_batch.hpp"
#include "capstack/geometry/capsule_distance.hpp"
#include "capstack/geometry/shape_distance.hpp"
#include "capstack/geometry/shapes.hpp"
#include "capstack/kinematics/kinematics.hpp"

#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <vector>

namespace capstack::collision {

// Velocity-damping parameters of one pair (docs/tasks.md): the constraint keeps d ≥ d_s and acts
// when d < d_i; epsilon is the approach speed allowed at d = d_i [m/s].
struct PairParams {
  double d_s = 0.03;     // safety distance [m]
  double d_i = 0.15;     // influence distance [m], > d_s
  double epsilon = 1.0;  // [m/s], > 0
  bool enabled = true;
};

struct Pair {
  std::string name;  // "<capsule A>|<capsule B>" or "<capsule>|object:<slot>"
  int a = -1;        // capsule index (robot)
  int b = -1;        // capsule index, or -1 for an object pair
  int object = -1;   // object slot for object pairs
  bool isObjectPair() const { return object >= 0; }
};

// One pair's closest points at the current tick, world frame; A is the robot capsule `a`, B the
// capsule `b` or the object. For a culled pair only `culled`, `evaluated` and a lower bound in
// `distance` are meaningful.
struct PairResult : geometry::SignedDistancePair {
  bool culled = false;     // bounding spheres farther apart than d_i; not computed exactly
  bool evaluated = false;  // computed (or culled) at the current tick
};

// An external object (an obstacle) in the world frame.
struct Object {
  std::string name;
  geometry::Shape shape = geometry::Sphere{0.05};
  Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
  Eigen::Vector3d v_WO = Eigen::Vector3d::Zero();  // linear velocity, when known [m/s]
  bool active = false;
};

struct EvaluationCounters {
  std::uint64_t evaluated = 0;  // exact closest-point computations
  std::uint64_t culled = 0;     // skipped by the bounding-sphere test (by candidates() or evaluate())
  std::uint64_t requests = 0;   // evaluate() calls (cache hits included)
};

struct CollisionSetup {
  std::vector<LinkCapsule> capsules;
  std::vector<LinkPair> disabled;   // from the SRDF
  PairParams self_defaults;         // for capsule–capsule pairs
  PairParams object_defaults{0.10, 0.25, 1.0, true};  // for capsule–object pairs
  int object_capacity = 8;
};

class CollisionMatrix {
 public:
  // Throws model::ModelError when a disabled pair names an unknown link or a parameter is invalid.
  CollisionMatrix(const model::RobotModel& model, CollisionSetup setup);

  const std::vector<LinkCapsule>& capsules() const { return capsules_; }
  const std::vector<Pair>& pairs() const { return pairs_; }
  int pairCount() const { return static_cast<int>(pairs_.size()); }
  int selfPairCount() const { return self_pairs_; }
  // -1 when absent. Capsule names in either order; an object pair as ("capsule", "<object name>").
  int findPair(const std::string& first, const std::string& second) const;
  int findCapsule(const std::string& name) const;

  // Parameters: change between ticks. setParams rejects d_i ≤ d_s, ε ≤ 0 or non-finite values.
  const PairParams& params(int pair) const { return params_[static_cast<std::size_t>(pair)]; }
  bool setParams(int pair, const PairParams& p);

  // Objects: up to object_capacity at once. Returns the slot, or -1 when full / invalid shape.
  int setObject(const std::string& name, const geometry::Shape& shape, const Eigen::Isometry3d& X_WO,
                const Eigen::Vector3d& v_WO = Eigen::Vector3d::Zero());
  bool removeObject(const std::string& name);
  int findObject(const std::string& name) const;
  const std::vector<Object>& objects() const { return objects_; }
  // A pair is live when enabled and, for object pairs, its slot holds an object.
  bool isLive(int pair) const;

  // Start a tick: capsule segments in the world frame from the kinematics. Allocation-free.
  void update(const kinematics::KinematicsData& kin);
  // The pair's closest points, computed at most once per tick; culled when the bounding spheres
  // are farther apart than d_i. Precondition: update() ran this tick, 0 ≤ pair < pairCount().
  const PairResult& evaluate(int pair);
  // The live pairs that the broad phase keeps at this tick (every live pair when it is off), in
  // ascending order: the pairs worth evaluate(); the others are culled and counted as such.
  // Computed on the first call after update() (again if objects or parameters change in between).
  const std::vector<int>& candidates();
  // On by default. Off: nothing is culled, every live pair is computed exactly (for comparison).
  void setBroadPhase(bool on);
  bool broadPhase() const { return broad_phase_; }
  // Evaluate every live pair: the batched path (self pairs four at a time across SIMD lanes),
  // e.g. for monitoring. Same results and counters as evaluate() on each live pair.
  void evaluateAll();
  // The pair's result without computing; `evaluated` is false when it was not asked for this tick.
  const PairResult& result(int pair) const { return results_[static_cast<std::size_t>(pair)]; }

  // World-frame centre segment of capsule c at the current tick.
  const Eigen::Vector3d& segmentStart(int c) const { return p0_W_[static_cast<std::size_t>(c)]; }
  const Eigen::Vector3d& segmentEnd(int c) const { return p1_W_[static_cast<std::size_t>(c)]; }

  const EvaluationCounters& tickCounters() const { return tick_counters_; }
  const EvaluationCounters& totalCounters() const { return total_counters_; }
  std::uint64_t tick() const { return tick_; }

 private:
  std::vector<LinkCapsule> capsules_;
  std::vector<Pair> pairs_;
  int self_pairs_ = 0;
  std::vector<PairParams> params_;
  std::vector<Object> objects_;
  std::vector<PairResult> results_;
  std::vector<std::uint64_t> stamp_;     // tick at which each pair was last evaluated
  std::vector<std::uint8_t> has_normal_; // the stored normal can serve as the next hint
  const PairResult& compute(std::size_t pair);  // evaluate() after the cache check
  // Marks the pair evaluated at this tick; true (and a lower bound in r.distance) when its
  // bounding spheres are farther apart than d_i.
  bool cull(std::size_t pair, PairResult& r);
  bool beyondReach(std::size_t pair, double& centre_distance2, double& bound_B) const;
  void sweep();  // fills candidates_
  void updateReach(std::size_t pair);

  bool broad_phase_ = true;
  std::vector<geometry::CapsulePairIndex> self_ab_;  // self pairs' capsules, compact for the sweep
  std::vector<double> reach_;              // self pairs: d_i + both bounding radii, NaN if disabled
  std::vector<int> candidates_;            // reserved for every pair
  std::uint64_t candidates_tick_ = 0;      // tick at which candidates_ was swept (0: stale)
  std::vector<std::uint64_t> swept_far_;   // tick at which the sweep counted the pair as culled
  std::vector<int> touched_;               // pairs marked evaluated at this tick (reserved)
  std::vector<Eigen::Vector3d> p0_W_, p1_W_, centre_W_;
  std::vector<geometry::PreparedSegment> segment_W_;  // p0_W_, p1_W_ prepared for the kernel
  std::vector<double> radius_;                         // capsule radii, contiguous for the batch
  std::vector<geometry::PreparedPairRef> batch_;       // evaluateAll's self pairs (reserved)
  std::vector<double> bound_radius_;  // bounding sphere of each capsule
  std::vector<double> object_bound_radius_;
  geometry::CapsuleShapeDistance shape_distance_;
  std::uint64_t tick_ = 0;
  EvaluationCounters tick_counters_, total_counters_;
};

}  // namespace capstack::collision
