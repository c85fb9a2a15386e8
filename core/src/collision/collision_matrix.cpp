#include "capstack/collision/collision_matrix.hpp"

#include "capstack/geometry/shape_distance.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

namespace capstack::collision {
namespace {

bool validParams(const PairParams& p) {
  return std::isfinite(p.d_s) && std::isfinite(p.d_i) && std::isfinite(p.epsilon) && p.d_i > p.d_s && p.epsilon > 0.0;
}

// Rigid body of every link: links joined only through fixed joints share one.
std::vector<int> rigidBodies(const model::RobotModel& m) {
  std::vector<int> body(m.links.size(), 0);
  for (std::size_t li = 1; li < m.links.size(); ++li) {
    const model::Joint& j = m.joints[static_cast<std::size_t>(m.links[li].parent_joint)];
    body[li] = j.type == model::JointType::Fixed ? body[static_cast<std::size_t>(j.parent_link)] : static_cast<int>(li);
  }
  return body;
}

// Parent body of each body (-1 for the root body), across exactly one movable joint.
int parentBody(const model::RobotModel& m, const std::vector<int>& body, int b) {
  const int pj = m.links[static_cast<std::size_t>(b)].parent_joint;
  if (pj < 0) return -1;
  return body[static_cast<std::size_t>(m.joints[static_cast<std::size_t>(pj)].parent_link)];
}

double boundingRadius(const geometry::Shape& s) {
  if (const auto* sp = std::get_if<geometry::Sphere>(&s)) return sp->radius;
  if (const auto* c = std::get_if<geometry::Capsule>(&s)) return c->radius + 0.5 * c->length;
  return 0.5 * std::get<geometry::Box>(s).size.norm();
}

bool validShape(const geometry::Shape& s) {
  if (const auto* sp = std::get_if<geometry::Sphere>(&s)) return std::isfinite(sp->radius) && sp->radius >= 0.0;
  if (const auto* c = std::get_if<geometry::Capsule>(&s))
    return std::isfinite(c->radius) && std::isfinite(c->length) && c->radius >= 0.0 && c->length >= 0.0;
  const auto& b = std::get<geometry::Box>(s);
  return b.size.allFinite() && (b.size.array() >= 0.0).all();
}

}  // namespace

CollisionMatrix::CollisionMatrix(const model::RobotModel& model, CollisionSetup setup)
    : capsules_(std::move(setup.capsules)) {
  if (!validParams(setup.self_defaults) || !validParams(setup.object_defaults))
    throw model::ModelError("collision defaults need d_i > d_s and epsilon > 0");
  if (setup.object_capacity < 0) throw model::ModelError("object_capacity must be >= 0");
  const std::vector<int> body = rigidBodies(model);
  std::set<std::pair<int, int>> disabled;
  for (const LinkPair& lp : setup.disabled) {
    const int l1 = model.linkIndex(lp.link1), l2 = model.linkIndex(lp.link2);
    if (l1 < 0 || l2 < 0)
      throw model::ModelError("disabled collision pair names unknown link '" + (l1 < 0 ? lp.link1 : lp.link2) + "'");
    disabled.insert({std::min(l1, l2), std::max(l1, l2)});
  }
  const int n = static_cast<int>(capsules_.size());
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const int la = capsules_[static_cast<std::size_t>(i)].link, lb = capsules_[static_cast<std::size_t>(j)].link;
      const int ba = body[static_cast<std::size_t>(la)], bb = body[static_cast<std::size_t>(lb)];
      if (ba == bb || parentBody(model, body, ba) == bb || parentBody(model, body, bb) == ba) continue;
      if (disabled.count({std::min(la, lb), std::max(la, lb)}) != 0) continue;
      pairs_.push_back({capsules_[static_cast<std::size_t>(i)].name + "|" + capsules_[static_cast<std::size_t>(j)].name, i, j, -1});
      params_.push_back(setup.self_defaults);
    }
  self_pairs_ = static_cast<int>(pairs_.size());
  objects_.resize(static_cast<std::size_t>(setup.object_capacity));
  for (int o = 0; o < setup.object_capacity; ++o)
    for (int i = 0; i < n; ++i) {
      pairs_.push_back({capsules_[static_cast<std::size_t>(i)].name + "|object:" + std::to_string(o), i, -1, o});
      params_.push_back(setup.object_defaults);
    }
  results_.resize(pairs_.size());
  stamp_.assign(pairs_.size(), 0);
  has_normal_.assign(pairs_.size(), 0);
  p0_W_.resize(capsules_.size());
  p1_W_.resize(capsules_.size());
  centre_W_.resize(capsules_.size());
  segment_W_.resize(capsules_.size());
  radius_.resize(capsules_.size());
  for (std::size_t c = 0; c < capsules_.size(); ++c) radius_[c] = capsules_[c].radius;
  batch_.reserve(static_cast<std::size_t>(self_pairs_));
  bound_radius_.resize(capsules_.size());
  for (std::size_t c = 0; c < capsules_.size(); ++c)
    bound_radius_[c] = 0.5 * (capsules_[c].b_L - capsules_[c].a_L).norm() + capsules_[c].radius;
  object_bound_radius_.assign(objects_.size(), 0.0);
  self_ab_.resize(static_cast<std::size_t>(self_pairs_));
  reach_.resize(static_cast<std::size_t>(self_pairs_));
  for (std::size_t k = 0; k < self_ab_.size(); ++k) {
    self_ab_[k] = {static_cast<std::uint32_t>(pairs_[k].a), static_cast<std::uint32_t>(pairs_[k].b)};
    updateReach(k);
  }
  candidates_.reserve(pairs_.size());
  swept_far_.assign(pairs_.size(), 0);
  touched_.reserve(pairs_.size());
}

void CollisionMatrix::updateReach(std::size_t k) {
  const PairParams& p = params_[k];
  // The same sum as in beyondReach(); NaN marks a disabled pair for the sweep.
  reach_[k] = p.enabled ? p.d_i + bound_radius_[self_ab_[k].a] + bound_radius_[self_ab_[k].b]
                        : std::numeric_limits<double>::quiet_NaN();
}

void CollisionMatrix::setBroadPhase(bool on) {
  broad_phase_ = on;
  candidates_tick_ = 0;
  std::fill(stamp_.begin(), stamp_.end(), 0);  // results of this tick may have been culled
}

int CollisionMatrix::findCapsule(const std::string& name) const {
  for (std::size_t c = 0; c < capsules_.size(); ++c)
    if (capsules_[c].name == name) return static_cast<int>(c);
  return -1;
}

int CollisionMatrix::findObject(const std::string& name) const {
  for (std::size_t o = 0; o < objects_.size(); ++o)
    if (objects_[o].active && objects_[o].name == name) return static_cast<int>(o);
  return -1;
}

int CollisionMatrix::findPair(const std::string& first, const std::string& second) const {
  const int a = findCapsule(first);
  int b = findCapsule(second);
  if (a < 0) {
    if (b < 0) return -1;
    return findPair(second, first);
  }
  if (b < 0) {
    const int o = findObject(second);
    if (o < 0) return -1;
    return self_pairs_ + o * static_cast<int>(capsules_.size()) + a;
  }
  const int lo = std::min(a, b), hi = std::max(a, b);
  for (int k = 0; k < self_pairs_; ++k)
    if (pairs_[static_cast<std::size_t>(k)].a == lo && pairs_[static_cast<std::size_t>(k)].b == hi) return k;
  return -1;
}

bool CollisionMatrix::setParams(int pair, const PairParams& p) {
  if (pair < 0 || pair >= pairCount() || !validParams(p)) return false;
  params_[static_cast<std::size_t>(pair)] = p;
  stamp_[static_cast<std::size_t>(pair)] = 0;  // the cull radius may have changed
  if (pair < self_pairs_) updateReach(static_cast<std::size_t>(pair));
  candidates_tick_ = 0;
  return true;
}

int CollisionMatrix::setObject(const std::string& name, const geometry::Shape& shape,
                               const Eigen::Isometry3d& X_WO, const Eigen::Vector3d& v_WO) {
  if (!validShape(shape) || !X_WO.matrix().allFinite() || !v_WO.allFinite()) return -1;
  int slot = findObject(name);
  if (slot < 0)
    for (std::size_t o = 0; o < objects_.size() && slot < 0; ++o)
      if (!objects_[o].active) slot = static_cast<int>(o);
  if (slot < 0) return -1;
  Object& obj = objects_[static_cast<std::size_t>(slot)];
  const bool renamed = !obj.active || obj.name != name;
  if (obj.name != name) obj.name = name;
  obj.shape = shape;
  obj.X_WO = X_WO;
  obj.v_WO = v_WO;
  obj.active = true;
  object_bound_radius_[static_cast<std::size_t>(slot)] = boundingRadius(shape);
  candidates_tick_ = 0;
  for (std::size_t c = 0; c < capsules_.size(); ++c) {
    const std::size_t k = static_cast<std::size_t>(self_pairs_) + static_cast<std::size_t>(slot) * capsules_.size() + c;
    stamp_[k] = 0;
    if (renamed) has_normal_[k] = 0;
  }
  return slot;
}

bool CollisionMatrix::removeObject(const std::string& name) {
  const int slot = findObject(name);
  if (slot < 0) return false;
  objects_[static_cast<std::size_t>(slot)].active = false;
  candidates_tick_ = 0;
  return true;
}

bool CollisionMatrix::isLive(int pair) const {
  const Pair& p = pairs_[static_cast<std::size_t>(pair)];
  return params_[static_cast<std::size_t>(pair)].enabled && (!p.isObjectPair() || objects_[static_cast<std::size_t>(p.object)].active);
}

void CollisionMatrix::update(const kinematics::KinematicsData& kin) {
  ++tick_;
  tick_counters_ = {};
  for (const int k : touched_) results_[static_cast<std::size_t>(k)].evaluated = false;
  touched_.clear();
  for (std::size_t c = 0; c < capsules_.size(); ++c) {
    const Eigen::Isometry3d& X = kin.X_WL[static_cast<std::size_t>(capsules_[c].link)];
    p0_W_[c] = X * capsules_[c].a_L;
    p1_W_[c] = X * capsules_[c].b_L;
    centre_W_[c] = 0.5 * (p0_W_[c] + p1_W_[c]);
    segment_W_[c] = geometry::prepare_segment(p0_W_[c].data(), p1_W_[c].data());
  }
}

const PairResult& CollisionMatrix::evaluate(int pair) {
  const std::size_t k = static_cast<std::size_t>(pair);
  ++tick_counters_.requests;
  ++total_counters_.requests;
  if (stamp_[k] == tick_) return results_[k];
  return compute(k);
}

namespace {

// One formula for the sweep and for evaluate(), so that both always take the same decision.
inline double squaredDistance(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double dx = a.x() - b.x(), dy = a.y() - b.y(), dz = a.z() - b.z();
  return dx * dx + dy * dy + dz * dz;
}

inline bool outOfReach(double reach, double centre_distance2) { return reach < 0.0 || centre_distance2 > reach * reach; }

}  // namespace

bool CollisionMatrix::beyondReach(std::size_t k, double& centre_distance2, double& bound_B) const {
  const Pair& p = pairs_[k];
  const std::size_t a = static_cast<std::size_t>(p.a);
  const Eigen::Vector3d& centre_B = p.isObjectPair() ? objects_[static_cast<std::size_t>(p.object)].X_WO.translation()
                                                     : centre_W_[static_cast<std::size_t>(p.b)];
  bound_B = p.isObjectPair() ? object_bound_radius_[static_cast<std::size_t>(p.object)]
                             : bound_radius_[static_cast<std::size_t>(p.b)];
  // Squared distances: the square root is only needed for pairs that are culled.
  const double reach = params_[k].d_i + bound_radius_[a] + bound_B;
  centre_distance2 = squaredDistance(centre_W_[a], centre_B);
  return outOfReach(reach, centre_distance2);
}

bool CollisionMatrix::cull(std::size_t k, PairResult& r) {
  stamp_[k] = tick_;
  if (!r.evaluated) touched_.push_back(static_cast<int>(k));
  r.evaluated = true;
  double centre_distance2 = 0.0, bound_B = 0.0;
  if (broad_phase_ && beyondReach(k, centre_distance2, bound_B)) {
    r.culled = true;
    r.distance = std::sqrt(centre_distance2) - bound_radius_[static_cast<std::size_t>(pairs_[k].a)] - bound_B;
    if (swept_far_[k] != tick_) {  // else candidates() has counted it
      ++tick_counters_.culled;
      ++total_counters_.culled;
    }
    return true;
  }
  r.culled = false;
  ++tick_counters_.evaluated;
  ++total_counters_.evaluated;
  return false;
}

const std::vector<int>& CollisionMatrix::candidates() {
  if (candidates_tick_ != tick_) sweep();
  return candidates_;
}

void CollisionMatrix::sweep() {
  candidates_.clear();
  std::uint64_t culled = 0;
  // A culled pair is counted once per tick, whether here or by evaluate().
  auto far = [&](std::size_t k) {
    if (stamp_[k] != tick_ && swept_far_[k] != tick_) {
      swept_far_[k] = tick_;
      ++culled;
    }
  };
  // Self pairs: compact arrays, no per-pair bookkeeping beyond the list.
  const std::size_t self = static_cast<std::size_t>(self_pairs_);
  for (std::size_t k = 0; k < self; ++k) {
    const double reach = reach_[k];
    if (std::isnan(reach)) continue;  // disabled
    const geometry::CapsulePairIndex ab = self_ab_[k];
    if (broad_phase_ && outOfReach(reach, squaredDistance(centre_W_[ab.a], centre_W_[ab.b]))) {
      far(k);
    } else {
      candidates_.push_back(static_cast<int>(k));
    }
  }
  const std::size_t nc = capsules_.size();
  for (std::size_t o = 0; o < objects_.size(); ++o) {
    if (!objects_[o].active) continue;
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t k = self + o * nc + c;
      if (!params_[k].enabled) continue;
      double centre_distance2 = 0.0, bound_B = 0.0;
      if (broad_phase_ && beyondReach(k, centre_distance2, bound_B)) {
        far(k);
      } else {
        candidates_.push_back(static_cast<int>(k));
      }
    }
  }
  tick_counters_.culled += culled;
  total_counters_.culled += culled;
  candidates_tick_ = tick_;
}

const PairResult& CollisionMatrix::compute(std::size_t k) {
  PairResult& r = results_[k];
  if (cull(k, r)) return r;
  const Pair& p = pairs_[k];
  const std::size_t a = static_cast<std::size_t>(p.a);
  const Eigen::Vector3d hint = has_normal_[k] != 0 ? r.nhat_BA_W : Eigen::Vector3d::Zero();
  if (!p.isObjectPair()) {
    // The kernel writes straight into the cached result (the hint was copied out above).
    const std::size_t b = static_cast<std::size_t>(p.b);
    const geometry::PreparedSegment& A = segment_W_[a];
    const geometry::PreparedSegment& B = segment_W_[b];
    geometry::detail::finish_capsule_pair(geometry::closest_points_segment_segment(A, B), A.p, A.d, radius_[a], B.p,
                                          B.d, radius_[b], hint, r);
  } else {
    const geometry::CapsuleSegment A{p0_W_[a], p1_W_[a], radius_[a]};
    const Object& obj = objects_[static_cast<std::size_t>(p.object)];
    static_cast<geometry::SignedDistancePair&>(r) = shape_distance_.compute(A, obj.shape, obj.X_WO, geometry::ShapeDistanceMethod::kPreferAnalytic, hint);
  }
  has_normal_[k] = 1;
  return r;
}

void CollisionMatrix::evaluateAll() {
  // Self pairs: cull one by one, then the survivors through the batched kernel.
  const std::size_t self = static_cast<std::size_t>(self_pairs_);
  std::uint64_t requests = 0;
  batch_.clear();
  for (std::size_t k = 0; k < self; ++k) {
    if (!params_[k].enabled) continue;
    ++requests;
    if (stamp_[k] == tick_) continue;
    PairResult& r = results_[k];
    if (cull(k, r)) continue;
    const Pair& p = pairs_[k];
    batch_.push_back({static_cast<std::uint32_t>(p.a), static_cast<std::uint32_t>(p.b), &r,
                      has_normal_[k] != 0 ? &r.nhat_BA_W : nullptr});
    has_normal_[k] = 1;
  }
  geometry::closest_points_prepared_capsule_pairs(segment_W_, radius_, batch_);
  // Object pairs of the objects present.
  const std::size_t nc = capsules_.size();
  for (std::size_t o = 0; o < objects_.size(); ++o) {
    if (!objects_[o].active) continue;
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t k = self + o * nc + c;
      if (!params_[k].enabled) continue;
      ++requests;
      if (stamp_[k] != tick_) compute(k);
    }
  }
  tick_counters_.requests += requests;
  total_counters_.requests += requests;
}

}  // namespace capstack::collision
