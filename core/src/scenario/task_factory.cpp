#include "capstack/scenario/task_factory.hpp"

#include "capstack/scenario/json_values.hpp"
#include "capstack/tasks/collision_avoidance_task.hpp"
#include "capstack/tasks/frame_task.hpp"
#include "capstack/tasks/gaze_task.hpp"
#include "capstack/tasks/joint_tasks.hpp"
#include "capstack/tasks/multi_point_task.hpp"

#include <algorithm>
#include <stdexcept>
#include <string_view>

namespace capstack::scenario {
namespace {

using nlohmann::json;
using Keys = std::vector<std::string_view>;

bool has(const Keys& keys, std::string_view key) { return std::find(keys.begin(), keys.end(), key) != keys.end(); }

std::string joined(const Keys& keys) {
  std::string s;
  for (const auto k : keys) s += (s.empty() ? "" : ", ") + std::string(k);
  return s;
}

// Every key of `obj` must be in `allowed`; the error names the first other one by its path.
void onlyKeys(const json& obj, const std::string& where, const Keys& allowed) {
  for (const auto& [key, v] : obj.items())
    if (!has(allowed, key)) throw std::invalid_argument(where + "." + key + ": unknown field (expected " + joined(allowed) + ")");
}

// The fields a task of each type takes: `spec` in its spec (scenario files, push_task,
// insert_task), `update` in a parameter update (update_task); nullptr for an unknown type.
struct TypeKeys {
  Keys spec, update;
};
const TypeKeys* typeKeys(std::string_view type) {
  auto keys = [](Keys fixed, Keys live) {
    Keys update{"gain", "damping", "max_speed", "max_angular_speed"};
    update.insert(update.end(), live.begin(), live.end());
    Keys spec{"name", "type"};
    spec.insert(spec.end(), fixed.begin(), fixed.end());
    spec.insert(spec.end(), update.begin(), update.end());
    return TypeKeys{spec, update};
  };
  static const std::vector<std::pair<std::string_view, TypeKeys>> table{
      {"position", keys({"link", "offset"}, {"target", "stall_speed", "stall_angular_speed", "stall_time"})},
      {"orientation", keys({"link", "offset"}, {"target", "stall_speed", "stall_angular_speed", "stall_time"})},
      {"pose", keys({"link", "offset"}, {"target", "stall_speed", "stall_angular_speed", "stall_time"})},
      {"gaze", keys({"link", "axis", "origin"}, {"target"})},
      {"joint_limits", keys({}, {"velocity_scale"})},
      {"posture", keys({}, {"weights", "reference", "stall_speed", "stall_time"})},
      {"collision", keys({}, {"self", "objects", "object_velocity", "braking_share"})},
      {"multi_point", keys({"points"}, {"targets"})},
  };
  for (const auto& [name, k] : table)
    if (name == type) return &k;
  return nullptr;
}

Eigen::Isometry3d offsetOf(const json& spec, const std::string& where) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  if (!spec.contains("offset")) return X;
  const json& o = spec["offset"];
  if (o.is_array()) {
    X.translation() = vec3(o, where + ".offset");
    return X;
  }
  if (!o.is_object()) throw std::invalid_argument(where + ".offset: expected [x, y, z] or {position, orientation}");
  onlyKeys(o, where + ".offset", {"position", "orientation"});
  if (o.contains("position")) X.translation() = vec3(o["position"], where + ".offset.position");
  if (o.contains("orientation")) X.linear() = quat(o["orientation"], where + ".offset.orientation").toRotationMatrix();
  return X;
}

// Joint-indexed vector from an array of nq numbers or an object {joint: value}; others keep `base`.
Eigen::VectorXd jointVector(const json& j, const model::RobotModel& model, Eigen::VectorXd base, const std::string& where) {
  if (j.is_array()) {
    if (static_cast<int>(j.size()) != model.nq)
      throw std::invalid_argument(where + ": expected " + std::to_string(model.nq) + " values");
    for (int i = 0; i < model.nq; ++i) base[i] = number(j[static_cast<std::size_t>(i)], where + "[" + std::to_string(i) + "]");
  } else if (j.is_object()) {
    for (const auto& [joint, value] : j.items()) {
      const int i = model.qIndex(joint);
      if (i < 0) throw std::invalid_argument(where + ": unknown joint '" + joint + "'");
      base[i] = number(value, where + "." + joint);
    }
  } else {
    throw std::invalid_argument(where + ": expected an array or an object {joint: value}");
  }
  return base;
}

// Checked setters shared by makeTask and updateTask; each validates everything before changing.
// When a task counts as stalled against a constraint (stall_hold.hpp): speeds ≥ 0 (0 = off), time > 0.
tasks::StallSettings stallSettings(const json& p, const char* speed_key, const tasks::StallSettings& now, const std::string& where) {
  const tasks::StallSettings s{numberOr(p, speed_key, now.speed, where), numberOr(p, "stall_time", now.time, where)};
  if (!(s.speed >= 0.0)) throw std::invalid_argument(where + "." + speed_key + ": must be >= 0 (0 switches the stall hold off)");
  if (!(s.time > 0.0)) throw std::invalid_argument(where + ".stall_time: must be > 0 [s]");
  return s;
}

bool stallChanged(const tasks::StallSettings& a, const tasks::StallSettings& b) { return a.speed != b.speed || a.time != b.time; }

bool applyFrame(tasks::FrameTask& t, const json& p, const std::string& where) {
  const tasks::StallSettings linear = stallSettings(p, "stall_speed", t.linearStall(), where);
  const tasks::StallSettings angular = stallSettings(p, "stall_angular_speed", t.angularStall(), where);
  const bool stall_changed = stallChanged(linear, t.linearStall()) || stallChanged(angular, t.angularStall());
  if (!p.contains("target")) {
    t.setStall(linear, angular);
    return stall_changed;
  }
  const json& target = p["target"];
  const std::string w = where + ".target";
  if (!target.is_object()) throw std::invalid_argument(w + ": expected {position?, orientation?, velocity?, angular_velocity?}");
  onlyKeys(target, w, {"position", "orientation", "velocity", "angular_velocity"});
  const bool wants_pos = t.mode() != tasks::FrameTask::Mode::Orientation;
  const bool wants_rot = t.mode() != tasks::FrameTask::Mode::Position;
  Eigen::Vector3d p_W = t.targetPosition(), v_W = Eigen::Vector3d::Zero(), w_W = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_W = t.targetOrientation();
  if (target.contains("position")) {
    if (!wants_pos) throw std::invalid_argument(w + ".position: an orientation task has no position target");
    p_W = vec3(target["position"], w + ".position");
  }
  if (target.contains("orientation")) {
    if (!wants_rot) throw std::invalid_argument(w + ".orientation: a position task has no orientation target");
    q_W = quat(target["orientation"], w + ".orientation");
  }
  if (target.contains("velocity")) v_W = vec3(target["velocity"], w + ".velocity");
  if (target.contains("angular_velocity")) w_W = vec3(target["angular_velocity"], w + ".angular_velocity");
  // Both quaternions normalised the same way: a target sent back as the model reports it is no change.
  const bool changed = p_W != t.targetPosition() || v_W != t.targetVelocity() || w_W != t.targetAngularVelocity() ||
                       (target.contains("orientation") &&
                        q_W.normalized().coeffs() != t.targetOrientation().normalized().coeffs());
  t.setTargetPosition(p_W, v_W);
  t.setTargetOrientation(q_W, w_W);
  t.setStall(linear, angular);
  return changed || stall_changed;
}

bool applyGaze(tasks::GazeTask& t, const json& p, const std::string& where) {
  if (!p.contains("target")) return false;
  const Eigen::Vector3d before = t.target();
  t.setTarget(vec3(p["target"], where + ".target"));
  return before != t.target();
}

bool applyJointLimits(tasks::JointLimitTask& t, const json& p, const std::string& where) {
  const double s = numberOr(p, "velocity_scale", t.velocityScale(), where);
  if (!(s > 0.0 && s <= 1.0)) throw std::invalid_argument(where + ".velocity_scale: must be in (0, 1]");
  if (p.contains("gain") && p["gain"].is_number() && p["gain"].get<double>() < 1.0)
    throw std::invalid_argument(where + ".gain: joint limits need k >= 1 (eq. 5.4 divides by k)");
  const bool changed = s != t.velocityScale();
  t.setVelocityScale(s);
  return changed;
}

bool applyPosture(tasks::PostureTask& t, const json& p, const model::RobotModel& model, const Eigen::VectorXd& home,
                  const std::string& where) {
  Eigen::VectorXd w = t.weights(), ref = t.reference();
  if (p.contains("weights")) w = jointVector(p["weights"], model, w, where + ".weights");
  if ((w.array() < 0.0).any()) throw std::invalid_argument(where + ".weights: must be >= 0");
  if (p.contains("reference")) {
    if (p["reference"] == "home") ref = home;
    else ref = jointVector(p["reference"], model, ref, where + ".reference");
  }
  const tasks::StallSettings stall = stallSettings(p, "stall_speed", t.stall(), where);
  const bool changed = w != t.weights() || ref != t.reference() || stallChanged(stall, t.stall());
  t.setWeights(w);
  t.setReference(ref);
  t.setStall(stall);
  return changed;
}

bool applyCollision(tasks::CollisionAvoidanceTask& t, const json& p, const std::string& where) {
  const tasks::CollisionAvoidanceTask::Options before = t.options();
  tasks::CollisionAvoidanceTask::Options o = before;
  o.self_pairs = boolOr(p, "self", o.self_pairs, where);
  o.object_pairs = boolOr(p, "objects", o.object_pairs, where);
  o.use_object_velocity = boolOr(p, "object_velocity", o.use_object_velocity, where);
  o.braking_share = numberOr(p, "braking_share", o.braking_share, where);
  if (!t.setOptions(o)) throw std::invalid_argument(where + ".braking_share: must be in (0, 1]");
  return o.self_pairs != before.self_pairs || o.object_pairs != before.object_pairs ||
         o.use_object_velocity != before.use_object_velocity || o.braking_share != before.braking_share;
}

bool applyMultiPoint(tasks::MultiPointTask& t, const json& p, const std::string& where) {
  if (!p.contains("targets")) return false;
  const json& targets = p["targets"];
  if (!targets.is_object()) throw std::invalid_argument(where + ".targets: expected {point: [x, y, z] | null}");
  struct Change { int point; bool clear; Eigen::Vector3d p; };
  std::vector<Change> changes;
  for (const auto& [point, value] : targets.items()) {
    const int i = t.findPoint(point);
    if (i < 0) throw std::invalid_argument(where + ".targets: unknown point '" + point + "'");
    if (value.is_null()) changes.push_back({i, true, Eigen::Vector3d::Zero()});
    else changes.push_back({i, false, vec3(value, where + ".targets." + point)});
  }
  bool changed = false;
  for (const Change& c : changes) {
    if (c.clear) {
      changed = changed || t.hasTarget(c.point);
      t.clearTarget(c.point);
    } else {
      changed = changed || !t.hasTarget(c.point) || t.target(c.point) != c.p || !t.targetVelocity(c.point).isZero(0.0);
      t.setTarget(c.point, c.p);
    }
  }
  return changed;
}

// `spec`: p is a whole task spec (name, type and the fixed fields allowed), else a parameter update.
// Returns whether any parameter changed.
bool apply(tasks::Task& task, const json& p, const controller::Controller& c, const std::string& where, bool spec) {
  if (!p.is_object()) throw std::invalid_argument(where + ": expected an object");
  // A spec's keys are checked by makeTask before the task is built.
  if (!spec) {
    if (const TypeKeys* keys = typeKeys(task.kind())) onlyKeys(p, where, keys->update);
  }
  const double gain = numberOr(p, "gain", task.gain(), where);
  const double damping = numberOr(p, "damping", task.damping(), where);
  if (gain < 0.0) throw std::invalid_argument(where + ".gain: must be >= 0");
  if (damping < 0.0) throw std::invalid_argument(where + ".damping: must be >= 0");
  const double max_speed = numberOr(p, "max_speed", task.maxSpeed(), where);
  const double max_angular_speed = numberOr(p, "max_angular_speed", task.maxAngularSpeed(), where);
  if (!(max_speed > 0.0)) throw std::invalid_argument(where + ".max_speed: must be > 0 [m/s]");
  if (!(max_angular_speed > 0.0)) throw std::invalid_argument(where + ".max_angular_speed: must be > 0 [rad/s]");
  // Each type-specific setter validates all its fields before it changes anything.
  bool changed = gain != task.gain() || damping != task.damping() || max_speed != task.maxSpeed() ||
                 max_angular_speed != task.maxAngularSpeed();
  if (auto* f = dynamic_cast<tasks::FrameTask*>(&task)) changed |= applyFrame(*f, p, where);
  else if (auto* g = dynamic_cast<tasks::GazeTask*>(&task)) changed |= applyGaze(*g, p, where);
  else if (auto* jl = dynamic_cast<tasks::JointLimitTask*>(&task)) changed |= applyJointLimits(*jl, p, where);
  else if (auto* po = dynamic_cast<tasks::PostureTask*>(&task)) changed |= applyPosture(*po, p, c.model(), c.home(), where);
  else if (auto* co = dynamic_cast<tasks::CollisionAvoidanceTask*>(&task)) changed |= applyCollision(*co, p, where);
  else if (auto* mp = dynamic_cast<tasks::MultiPointTask*>(&task)) changed |= applyMultiPoint(*mp, p, where);
  task.setGain(gain);
  task.setDamping(damping);
  task.setSpeedLimits(max_speed, max_angular_speed);
  return changed;
}

}  // namespace

std::shared_ptr<tasks::Task> makeTask(const json& spec, const controller::Controller& c) {
  if (!spec.is_object()) throw std::invalid_argument("task spec: expected an object");
  const std::string name = string(spec, "name", "task spec");
  const std::string where = "task '" + name + "'";
  const std::string type = string(spec, "type", where);
  if (const TypeKeys* keys = typeKeys(type)) onlyKeys(spec, where, keys->spec);
  const model::RobotModel& m = c.model();
  std::shared_ptr<tasks::Task> task;
  if (type == "position" || type == "orientation" || type == "pose") {
    const auto mode = type == "position" ? tasks::FrameTask::Mode::Position
                      : type == "orientation" ? tasks::FrameTask::Mode::Orientation
                                              : tasks::FrameTask::Mode::Pose;
    auto f = std::make_shared<tasks::FrameTask>(name, m, string(spec, "link", where), mode, offsetOf(spec, where));
    f->holdCurrent(c.kinematics());
    task = f;
  } else if (type == "gaze") {
    const Eigen::Vector3d axis = spec.contains("axis") ? vec3(spec["axis"], where + ".axis") : Eigen::Vector3d::UnitX();
    const Eigen::Vector3d origin = spec.contains("origin") ? vec3(spec["origin"], where + ".origin") : Eigen::Vector3d::Zero();
    auto g = std::make_shared<tasks::GazeTask>(name, m, string(spec, "link", where), axis, origin);
    // Until told otherwise, look 1 m ahead along the current axis.
    const Eigen::Isometry3d& X = c.kinematics().X_WL[static_cast<std::size_t>(g->link())];
    g->setTarget(X * origin + X.linear() * axis.normalized());
    task = g;
  } else if (type == "joint_limits") {
    task = std::make_shared<tasks::JointLimitTask>(name, m);
  } else if (type == "posture") {
    auto p = std::make_shared<tasks::PostureTask>(name, m);
    p->setReference(c.q());
    task = p;
  } else if (type == "collision") {
    task = std::make_shared<tasks::CollisionAvoidanceTask>(name, m, c.collisions(), tasks::CollisionAvoidanceTask::Options{});
  } else if (type == "multi_point") {
    if (!spec.contains("points") || !spec["points"].is_array() || spec["points"].empty())
      throw std::invalid_argument(where + ": needs a non-empty \"points\" array");
    std::vector<tasks::MultiPointTask::Point> points;
    for (const json& p : spec["points"]) {
      const std::string pw = where + ".points";
      tasks::MultiPointTask::Point pt;
      pt.name = string(p, "name", pw);
      onlyKeys(p, pw + "." + pt.name, {"name", "link", "offset", "weight"});
      const std::string link = string(p, "link", pw + "." + pt.name);
      pt.link = m.linkIndex(link);
      if (pt.link < 0) throw std::invalid_argument(pw + "." + pt.name + ": unknown link '" + link + "'");
      if (p.contains("offset")) pt.p_L = vec3(p["offset"], pw + "." + pt.name + ".offset");
      pt.weight = numberOr(p, "weight", 1.0, pw + "." + pt.name);
      points.push_back(pt);
    }
    task = std::make_shared<tasks::MultiPointTask>(name, m, std::move(points));
  } else {
    throw std::invalid_argument(where + ": unknown type '" + type +
                                "' (position, orientation, pose, gaze, joint_limits, posture, collision, multi_point)");
  }
  apply(*task, spec, c, where, true);
  return task;
}

bool updateTask(tasks::Task& task, const json& params, const controller::Controller& c, const std::string& where) {
  return apply(task, params, c, where.empty() ? "task '" + task.name() + "'" : where, false);
}

json describeTask(const tasks::Task& task, const model::RobotModel& model) {
  json j{{"name", task.name()}, {"type", task.kind()}, {"gain", task.gain()}, {"damping", task.damping()}, {"error", task.error()}};
  if (const auto* f = dynamic_cast<const tasks::FrameTask*>(&task)) {
    j["link"] = model.links[static_cast<std::size_t>(f->link())].name;
    json target = json::object();
    if (f->mode() != tasks::FrameTask::Mode::Orientation) target["position"] = toJson(f->targetPosition());
    if (f->mode() != tasks::FrameTask::Mode::Position) target["orientation"] = toJson(f->targetOrientation());
    j["target"] = target;
    j["max_speed"] = f->maxSpeed();
    j["max_angular_speed"] = f->maxAngularSpeed();
    j["stall_speed"] = f->linearStall().speed;
    j["stall_angular_speed"] = f->angularStall().speed;
    j["stall_time"] = f->linearStall().time;
    j["stalled"] = f->stalled();
  } else if (const auto* g = dynamic_cast<const tasks::GazeTask*>(&task)) {
    j["link"] = model.links[static_cast<std::size_t>(g->link())].name;
    j["target"] = toJson(g->target());
    j["max_angular_speed"] = g->maxAngularSpeed();
  } else if (const auto* mp = dynamic_cast<const tasks::MultiPointTask*>(&task)) {
    json points = json::array();
    for (int i = 0; i < static_cast<int>(mp->points().size()); ++i) {
      const auto& p = mp->points()[static_cast<std::size_t>(i)];
      points.push_back({{"name", p.name}, {"link", model.links[static_cast<std::size_t>(p.link)].name}, {"weight", p.weight},
                        {"target", mp->hasTarget(i) ? toJson(mp->target(i)) : json(nullptr)}});
    }
    j["points"] = points;
    j["max_speed"] = mp->maxSpeed();
  } else if (const auto* co = dynamic_cast<const tasks::CollisionAvoidanceTask*>(&task)) {
    j["self"] = co->options().self_pairs;
    j["objects"] = co->options().object_pairs;
    j["object_velocity"] = co->options().use_object_velocity;
    j["braking_share"] = co->options().braking_share;
  } else if (const auto* jl = dynamic_cast<const tasks::JointLimitTask*>(&task)) {
    j["velocity_scale"] = jl->velocityScale();
  }
  return j;
}

}  // namespace capstack::scenario
