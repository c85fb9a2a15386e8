#include "foxglove/encoder.hpp"

#include "protocol/state_json.hpp"

#include <algorithm>
#include <cmath>

namespace capstack::foxglove {
namespace {

using nlohmann::json;

// Micrometres and micro-units are plenty for a viewer and keep the JSON short.
double r6(double v) { return std::isfinite(v) ? std::round(v * 1e6) / 1e6 : 0.0; }

json vec(const Eigen::Vector3d& v) { return {{"x", r6(v.x())}, {"y", r6(v.y())}, {"z", r6(v.z())}}; }
json quat(const Eigen::Quaterniond& q) { return {{"x", r6(q.x())}, {"y", r6(q.y())}, {"z", r6(q.z())}, {"w", r6(q.w())}}; }
json pose(const Eigen::Vector3d& p, const Eigen::Quaterniond& q = Eigen::Quaterniond::Identity()) {
  return {{"position", vec(p)}, {"orientation", quat(q)}};
}
json rgba(double r, double g, double b, double a) { return {{"r", r}, {"g", g}, {"b", b}, {"a", a}}; }
json stamp(std::uint64_t ns) { return {{"sec", ns / 1000000000ULL}, {"nsec", ns % 1000000000ULL}}; }

json entity(const std::string& id, const std::string& frame, std::uint64_t ns) {
  return {{"timestamp", stamp(ns)}, {"frame_id", frame}, {"id", id}, {"lifetime", {{"sec", 0}, {"nsec", 0}}},
          {"frame_locked", false}, {"metadata", json::array()}, {"arrows", json::array()}, {"cubes", json::array()},
          {"spheres", json::array()}, {"cylinders", json::array()}, {"lines", json::array()}, {"triangles", json::array()},
          {"texts", json::array()}, {"models", json::array()}};
}

void meta(json& e, const std::string& key, const std::string& value) { e["metadata"].push_back({{"key", key}, {"value", value}}); }

json sphere(const Eigen::Vector3d& p, double diameter, const json& colour) {
  return {{"pose", pose(p)}, {"size", vec({diameter, diameter, diameter})}, {"color", colour}};
}

// A capsule from a to b of radius r: a cylinder (along its z axis) capped by two spheres.
void capsule(json& e, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius, const json& colour) {
  const Eigen::Vector3d axis = b - a;
  const double length = axis.norm();
  const Eigen::Quaterniond q = length > 1e-12 ? Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis / length)
                                              : Eigen::Quaterniond::Identity();
  e["cylinders"].push_back({{"pose", pose(0.5 * (a + b), q)},
                            {"size", vec({2 * radius, 2 * radius, length})},
                            {"bottom_scale", 1},
                            {"top_scale", 1},
                            {"color", colour}});
  e["spheres"].push_back(sphere(a, 2 * radius, colour));
  e["spheres"].push_back(sphere(b, 2 * radius, colour));
}

json line(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double thickness, const json& colour) {
  return {{"type", 2}, {"pose", pose(Eigen::Vector3d::Zero())}, {"thickness", thickness}, {"scale_invariant", false},
          {"points", {vec(a), vec(b)}}, {"color", colour}, {"colors", json::array()}, {"indices", json::array()}};
}

// Red at or below the safety distance d_s, green at or beyond the influence distance d_i, through
// yellow in between.
json distanceColour(double d, double d_s, double d_i) {
  const double t = d_i > d_s ? std::clamp((d - d_s) / (d_i - d_s), 0.0, 1.0) : (d > d_s ? 1.0 : 0.0);
  const double r = t < 0.5 ? 1.0 : 2.0 * (1.0 - t);
  const double g = t < 0.5 ? 2.0 * t : 1.0;
  return rgba(r6(r), r6(0.15 + 0.7 * g), 0.1, 1.0);
}

}  // namespace

Encoder::Encoder(server::ControlLoop& loop) : loop_(loop) { refreshModel(); }

void Encoder::refreshModel() {
  auto doc_text = loop_.modelDocument();
  if (!doc_text || doc_text == model_doc_) return;
  model_doc_ = doc_text;
  const json doc = json::parse(*doc_text, nullptr, false);
  if (doc.is_discarded()) return;
  link_names_.clear();
  link_parents_.clear();
  for (const auto& l : doc.value("links", json::array())) link_names_.push_back(l.value("name", ""));
  for (const auto& l : doc.value("links", json::array())) {
    const auto& p = l["parent"];
    const auto it = p.is_string() ? std::find(link_names_.begin(), link_names_.end(), p.get<std::string>()) : link_names_.end();
    link_parents_.push_back(it == link_names_.end() ? -1 : static_cast<int>(it - link_names_.begin()));
  }
  world_ = "world";
  for (std::size_t i = 0; i < link_parents_.size(); ++i)
    if (link_parents_[i] < 0) {
      world_ = link_names_[i];
      break;
    }
  capsule_names_.clear();
  capsule_links_.clear();
  for (const auto& c : doc.value("capsules", json::array())) {
    capsule_names_.push_back(c.value("name", ""));
    capsule_links_.push_back(c.value("link", ""));
  }
  joint_names_.clear();
  for (const auto& j : doc.value("joints", json::array())) joint_names_.push_back(j.value("name", ""));
  pairs_.clear();
  for (const auto& p : doc.value("pairs", json::array())) pairs_.push_back({p.value("name", ""), p.value("d_s", 0.0), p.value("d_i", 0.0)});
}

void Encoder::begin(const Snapshot& snapshot) {
  refreshModel();
  snapshot_ = &snapshot;
  stamp_ns_ = static_cast<std::uint64_t>(std::max(0.0, snapshot.stamp) * 1e9);
  for (auto& c : cache_) c.reset();
}

SharedText Encoder::payload(Topic topic) {
  auto& slot = cache_[static_cast<std::size_t>(topic)];
  if (slot || !snapshot_) return slot;
  std::string out;
  switch (topic) {
    case Topic::Scene: out = scene(); break;
    case Topic::Transforms: out = transforms(); break;
    case Topic::Distances: out = distances(); break;
    case Topic::Tasks: out = tasks(); break;
    case Topic::Timing: out = timing(); break;
    case Topic::Robot: out = robot(); break;
    case Topic::Joints: out = joints(); break;
    case Topic::Events: return nullptr;
  }
  slot = std::make_shared<const std::string>(std::move(out));
  return slot;
}

std::string Encoder::scene() const {
  const Snapshot& s = *snapshot_;
  json entities = json::array();
  const json capsule_colour = rgba(0.55, 0.65, 0.8, 0.55);
  for (std::size_t i = 0; i < s.capsules.size(); ++i) {
    const auto& c = s.capsules[i];
    const std::string name = i < capsule_names_.size() ? capsule_names_[i] : "capsule_" + std::to_string(i);
    json e = entity("capsule/" + name, world_, stamp_ns_);
    capsule(e, c.head<3>(), c.segment<3>(3), c[6], capsule_colour);
    meta(e, "radius", std::to_string(c[6]));
    if (i < capsule_links_.size()) meta(e, "link", capsule_links_[i]);
    entities.push_back(std::move(e));
  }
  for (const auto& p : s.pairs) {
    const auto pi = static_cast<std::size_t>(p.pair);
    const std::string name = pi < pairs_.size() ? pairs_[pi].name : "pair_" + std::to_string(p.pair);
    const double d_s = pi < pairs_.size() ? pairs_[pi].d_s : 0.0, d_i = pi < pairs_.size() ? pairs_[pi].d_i : 0.0;
    json e = entity("pair/" + name, world_, stamp_ns_);
    e["lines"].push_back(line(p.a, p.b, p.active ? 0.006 : 0.003, distanceColour(p.distance, d_s, d_i)));
    meta(e, "distance", std::to_string(p.distance));
    meta(e, "active", p.active ? "true" : "false");
    entities.push_back(std::move(e));
  }
  for (std::size_t i = 0; i < s.object_count; ++i) {
    const auto& o = s.objects[i];
    json e = entity("object/" + o.name, world_, stamp_ns_);
    const json colour = o.stale ? rgba(0.5, 0.5, 0.5, 0.5) : rgba(1.0, 0.55, 0.1, 0.8);
    if (o.shape == 0) {
      e["spheres"].push_back(sphere(o.position, 2 * o.dims.x(), colour));
    } else if (o.shape == 1) {
      e["cubes"].push_back({{"pose", pose(o.position, o.orientation)}, {"size", vec(o.dims)}, {"color", colour}});
    } else {
      const Eigen::Vector3d half = o.orientation * Eigen::Vector3d(0, 0, 0.5 * o.dims.y());
      capsule(e, o.position - half, o.position + half, o.dims.x(), colour);
    }
    if (o.stale) meta(e, "stale", "true");
    entities.push_back(std::move(e));
  }
  const json target_colour = rgba(0.1, 0.8, 1.0, 0.9);
  for (const auto& t : s.tasks) {
    using T = server::TaskSnap::Target;
    if (t.target == T::None) continue;
    json e = entity("target/" + t.name, world_, stamp_ns_);
    if (t.target == T::Position || t.target == T::Pose || t.target == T::Gaze) {
      e["spheres"].push_back(sphere(t.position, 0.03, target_colour));
      if (t.target != T::Gaze) e["lines"].push_back(line(t.current, t.position, 0.003, target_colour));
    }
    if (t.target == T::Orientation || t.target == T::Pose) {
      const Eigen::Vector3d at = t.target == T::Pose ? t.position : t.current;
      for (int k = 0; k < 3; ++k) {
        Eigen::Vector3d axis = Eigen::Vector3d::Zero();
        axis[k] = 0.08;
        e["lines"].push_back(line(at, at + t.orientation * axis, 0.004, rgba(k == 0, k == 1, k == 2, 1.0)));
      }
    }
    for (std::size_t k = 0; k < t.point_names.size(); ++k)
      if (t.point_has_target[k]) e["spheres"].push_back(sphere(t.point_targets[k], 0.03, target_colour));
    meta(e, "error", std::to_string(t.error));
    entities.push_back(std::move(e));
  }
  // Entities that are gone (a removed object, a pair no longer near) must not linger: every
  // update replaces the whole scene. Self-contained, so a dropped update loses nothing.
  const json deletions = json::array({{{"timestamp", stamp(stamp_ns_)}, {"type", 1}, {"id", ""}}});
  return json{{"deletions", deletions}, {"entities", std::move(entities)}}.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string Encoder::transforms() const {
  const Snapshot& s = *snapshot_;
  json list = json::array();
  const auto n = std::min(s.links.size(), link_names_.size());
  auto poseOf = [&](std::size_t i) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = s.links[i].head<3>();
    X.linear() = Eigen::Quaterniond(s.links[i][6], s.links[i][3], s.links[i][4], s.links[i][5]).normalized().toRotationMatrix();
    return X;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const int parent = link_parents_[i];
    if (parent < 0 || static_cast<std::size_t>(parent) >= n) continue;
    const Eigen::Isometry3d X = poseOf(static_cast<std::size_t>(parent)).inverse() * poseOf(i);
    list.push_back({{"timestamp", stamp(stamp_ns_)},
                    {"parent_frame_id", link_names_[static_cast<std::size_t>(parent)]},
                    {"child_frame_id", link_names_[i]},
                    {"translation", vec(X.translation())},
                    {"rotation", quat(Eigen::Quaterniond(X.linear()))}});
  }
  return json{{"transforms", std::move(list)}}.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string Encoder::distances() const {
  const Snapshot& s = *snapshot_;
  json pairs = json::array();
  double min_d = INFINITY;
  std::string min_name;
  for (const auto& p : s.pairs) {
    const auto pi = static_cast<std::size_t>(p.pair);
    const bool known = pi < pairs_.size();
    const std::string name = known ? pairs_[pi].name : "pair_" + std::to_string(p.pair);
    pairs.push_back({{"name", name}, {"distance", r6(p.distance)}, {"d_s", known ? pairs_[pi].d_s : 0.0},
                     {"d_i", known ? pairs_[pi].d_i : 0.0}, {"active", p.active}});
    if (p.distance < min_d) {
      min_d = p.distance;
      min_name = name;
    }
  }
  json out{{"tick", s.tick}, {"culled", s.culled}, {"pairs", std::move(pairs)}};
  if (std::isfinite(min_d)) {  // no pair evaluated: no minimum
    out["min_distance"] = r6(min_d);
    out["min_pair"] = min_name;
  }
  return out.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string Encoder::tasks() const {
  const Snapshot& s = *snapshot_;
  json levels = json::array(), tasks = json::array(), errors = json::object();
  for (std::size_t li = 0; li < s.levels.size(); ++li) {
    const auto& l = s.levels[li];
    levels.push_back({{"level", li}, {"rows", l.rows}, {"active", l.active}, {"residual", l.residual}});
  }
  for (const auto& t : s.tasks) {
    tasks.push_back({{"name", t.name}, {"level", t.level}, {"error", t.error}});
    errors[t.name] = t.error;
  }
  return json{{"tick", s.tick}, {"levels", std::move(levels)}, {"tasks", std::move(tasks)}, {"errors", std::move(errors)}}.dump(
      -1, ' ', false, json::error_handler_t::replace);
}

std::string Encoder::timing() const {
  const Snapshot& s = *snapshot_;
  const auto& t = s.timing;
  return json{{"tick", s.tick},       {"iterations", s.iterations}, {"kinematics", t.kinematics}, {"distances", t.distances},
              {"assembly", t.assembly}, {"solve", t.solve},           {"integrate", t.integrate},   {"total", t.total},
              {"jitter", s.jitter}}
      .dump();
}

std::string Encoder::robot() const {
  const Snapshot& s = *snapshot_;
  json out{{"tick", s.tick},          {"time", s.time},         {"status", server::protocol::statusName(s.status)},
           {"held", s.held},          {"estop", s.estop},       {"watchdog", s.watchdog},
           {"stack_version", s.stack_version}};
  if (s.operator_session) out["operator"] = s.operator_session;  // absent: nobody holds the role
  return out.dump();
}

std::string Encoder::joints() const {
  const Snapshot& s = *snapshot_;
  json pos = json::array(), vel = json::array();
  for (Eigen::Index i = 0; i < s.q.size(); ++i) pos.push_back(s.q[i]);
  for (Eigen::Index i = 0; i < s.qdot.size(); ++i) vel.push_back(s.qdot[i]);
  return json{{"tick", s.tick}, {"name", joint_names_}, {"position", std::move(pos)}, {"velocity", std::move(vel)}}.dump(
      -1, ' ', false, json::error_handler_t::replace);
}

std::string Encoder::logMessage(const json& event, std::uint64_t stamp_ns) {
  const std::string kind = event.value("event", std::string("event"));
  int level = 2;  // info
  if (kind == "estop" || kind == "watchdog" || kind == "object_stale" || kind == "shutdown") level = 3;  // warning
  return json{{"timestamp", stamp(stamp_ns)}, {"level", level},  {"message", event.dump(-1, ' ', false, json::error_handler_t::replace)},
              {"name", "capstack." + kind},   {"file", ""},      {"line", 0}}
      .dump(-1, ' ', false, json::error_handler_t::replace);
}

}  // namespace capstack::foxglove
