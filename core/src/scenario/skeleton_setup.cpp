#include "capstack/scenario/skeleton_setup.hpp"

#include "capstack/scenario/json_values.hpp"

#include <stdexcept>

namespace capstack::scenario {
namespace {

using json = nlohmann::json;

void onlyKeys(const json& j, std::initializer_list<const char*> keys, const std::string& where) {
  if (!j.is_object()) throw std::invalid_argument(where + ": expected an object");
  for (const auto& [k, v] : j.items()) {
    bool known = false;
    for (const char* key : keys) known = known || k == key;
    if (!known) throw std::invalid_argument(where + "." + k + ": unknown field");
  }
}

double positive(const json& obj, const char* key, double fallback, const std::string& where, bool allow_zero = false) {
  const double v = numberOr(obj, key, fallback, where);
  if (allow_zero ? v < 0.0 : !(v > 0.0))
    throw std::invalid_argument(where + "." + key + (allow_zero ? ": must be >= 0" : ": must be > 0"));
  return v;
}

std::string linkName(const json& obj, const char* key, const std::string& fallback, const std::string& where) {
  if (!obj.contains(key)) return fallback;
  return string(obj, key, where);
}

void arm(const json& j, retargeting::RobotArmLinks& links, const std::string& where) {
  onlyKeys(j, {"shoulder", "elbow", "wrist"}, where);
  links.shoulder = linkName(j, "shoulder", links.shoulder, where);
  links.elbow = linkName(j, "elbow", links.elbow, where);
  links.wrist = linkName(j, "wrist", links.wrist, where);
}

}  // namespace

SkeletonSetup parseSkeletonSetup(const json& j, SkeletonSetup s, const std::string& where) {
  onlyKeys(j, {"enabled", "disabled_reason", "task", "gaze_task", "yield", "reference", "min_confidence", "filter", "max_jump", "reach_fraction", "scaling",
               "median_window", "max_velocity", "links", "sources", "outliers", "straight_arm"},
           where);
  auto& r = s.retarget;
  if (j.contains("enabled")) {  // disabled_reason (as toJson writes it) is informational
    s.enabled = boolOr(j, "enabled", true, where);
    s.disabled_reason = s.enabled ? ""
                        : j.contains("disabled_reason") && j["disabled_reason"].is_string() ? j["disabled_reason"].get<std::string>()
                                                                                           : where + ".enabled is false";
  }
  if (j.contains("task")) s.task = string(j, "task", where);
  if (j.contains("gaze_task")) s.gaze_task = j["gaze_task"].is_null() ? std::string() : string(j, "gaze_task", where);
  if (j.contains("yield")) {
    if (!j["yield"].is_array()) throw std::invalid_argument(where + ".yield: expected an array of task names");
    s.yield.clear();
    for (const auto& n : j["yield"]) {
      if (!n.is_string()) throw std::invalid_argument(where + ".yield: expected an array of task names");
      s.yield.push_back(n.get<std::string>());
    }
  }
  if (j.contains("reference")) {
    const std::string ref = string(j, "reference", where);
    if (ref != "home" && ref != "current") throw std::invalid_argument(where + ".reference: expected \"home\" or \"current\"");
    s.relative_to_current = ref == "current";
  }
  if (j.contains("min_confidence")) {
    r.min_confidence = number(j["min_confidence"], where + ".min_confidence");
    if (r.min_confidence < 0.0 || r.min_confidence > 1.0) throw std::invalid_argument(where + ".min_confidence: must be in [0, 1]");
  }
  if (j.contains("filter")) {
    const json& f = j["filter"];
    const std::string w = where + ".filter";
    onlyKeys(f, {"min_cutoff", "beta", "d_cutoff"}, w);
    r.filter.min_cutoff = positive(f, "min_cutoff", r.filter.min_cutoff, w);
    r.filter.beta = positive(f, "beta", r.filter.beta, w, true);
    r.filter.derivative_cutoff = positive(f, "d_cutoff", r.filter.derivative_cutoff, w);
  }
  r.max_jump = positive(j, "max_jump", r.max_jump, where);
  r.max_velocity = positive(j, "max_velocity", r.max_velocity, where, true);
  r.reach_fraction = positive(j, "reach_fraction", r.reach_fraction, where);
  if (r.reach_fraction > 1.0) throw std::invalid_argument(where + ".reach_fraction: must be in (0, 1]");
  if (j.contains("median_window")) {
    if (!j["median_window"].is_number_integer() || j["median_window"].get<long long>() < 1 || j["median_window"].get<long long>() > 1000)
      throw std::invalid_argument(where + ".median_window: expected an integer in [1, 1000]");
    r.median_window = j["median_window"].get<int>();
  }
  if (j.contains("outliers")) {
    const json& o = j["outliers"];
    const std::string w = where + ".outliers";
    onlyKeys(o, {"max_speed", "bone_tolerance", "hold_time", "bone_window"}, w);
    r.outliers.max_speed = positive(o, "max_speed", r.outliers.max_speed, w);
    r.outliers.bone_tolerance = positive(o, "bone_tolerance", r.outliers.bone_tolerance, w);
    r.outliers.hold_time = positive(o, "hold_time", r.outliers.hold_time, w, true);
    if (o.contains("bone_window")) {
      if (!o["bone_window"].is_number_integer() || o["bone_window"].get<long long>() < 1 || o["bone_window"].get<long long>() > 1000)
        throw std::invalid_argument(w + ".bone_window: expected an integer in [1, 1000]");
      r.outliers.bone_window = o["bone_window"].get<int>();
    }
  }
  if (j.contains("straight_arm")) {
    const json& a = j["straight_arm"];
    const std::string w = where + ".straight_arm";
    onlyKeys(a, {"below", "above"}, w);
    r.straight_below = positive(a, "below", r.straight_below, w, true);
    r.straight_above = positive(a, "above", r.straight_above, w, true);
    if (r.straight_above < r.straight_below) throw std::invalid_argument(w + ": above must be >= below");
    if (r.straight_above > 3.0) throw std::invalid_argument(w + ".above: must be <= 3 rad");
  }
  if (j.contains("scaling")) {
    const auto m = retargeting::scalingFromName(string(j, "scaling", where));
    if (!m) throw std::invalid_argument(where + ".scaling: expected \"limb\", \"arm\" or \"none\"");
    r.scaling = *m;
  }
  if (j.contains("links")) {
    const json& l = j["links"];
    const std::string w = where + ".links";
    onlyKeys(l, {"torso", "head", "left", "right"}, w);
    r.torso_link = linkName(l, "torso", r.torso_link, w);
    r.head_link = linkName(l, "head", r.head_link, w);
    if (l.contains("left")) arm(l["left"], r.left, w + ".left");
    if (l.contains("right")) arm(l["right"], r.right, w + ".right");
  }
  if (j.contains("sources")) {
    const json& srcs = j["sources"];
    if (!srcs.is_object()) throw std::invalid_argument(where + ".sources: expected {name: {up, forward, mirror}}");
    for (const auto& [name, v] : srcs.items()) {
      const std::string w = where + ".sources." + name;
      if (v.is_null()) {  // removes the source
        s.sources.erase(name);
        continue;
      }
      onlyKeys(v, {"up", "forward", "mirror"}, w);
      SkeletonSource src = s.sources.count(name) ? s.sources[name] : SkeletonSource{};
      if (v.contains("up") != v.contains("forward")) throw std::invalid_argument(w + ": give both up and forward");
      if (v.contains("up")) {
        try {
          src.axes = retargeting::makeAxisConvention(vec3(v["up"], w + ".up"), vec3(v["forward"], w + ".forward"));
        } catch (const std::invalid_argument& e) {
          throw std::invalid_argument(w + ": " + e.what());
        }
        src.has_axes = true;
      }
      src.mirror = boolOr(v, "mirror", src.mirror, w);
      s.sources[name] = src;
    }
  }
  return s;
}

json toJson(const SkeletonSetup& s) {
  const auto& r = s.retarget;
  json sources = json::object();
  for (const auto& [name, src] : s.sources) {
    json j{{"mirror", src.mirror}};
    if (src.has_axes) {
      j["up"] = toJson(src.axes.up);
      j["forward"] = toJson(src.axes.forward);
    }
    sources[name] = j;
  }
  auto armJson = [](const retargeting::RobotArmLinks& a) { return json{{"shoulder", a.shoulder}, {"elbow", a.elbow}, {"wrist", a.wrist}}; };
  return {{"enabled", s.enabled},
          {"disabled_reason", s.enabled ? json(nullptr) : json(s.disabled_reason)},
          {"task", s.task},
          {"gaze_task", s.gaze_task.empty() ? json(nullptr) : json(s.gaze_task)},
          {"yield", s.yield},
          {"reference", s.relative_to_current ? "current" : "home"},
          {"min_confidence", r.min_confidence},
          {"filter", {{"min_cutoff", r.filter.min_cutoff}, {"beta", r.filter.beta}, {"d_cutoff", r.filter.derivative_cutoff}}},
          {"max_jump", r.max_jump},
          {"max_velocity", r.max_velocity},
          {"reach_fraction", r.reach_fraction},
          {"scaling", retargeting::toString(r.scaling)},
          {"median_window", r.median_window},
          {"outliers", {{"max_speed", r.outliers.max_speed}, {"bone_tolerance", r.outliers.bone_tolerance},
                        {"hold_time", r.outliers.hold_time}, {"bone_window", r.outliers.bone_window}}},
          {"straight_arm", {{"below", r.straight_below}, {"above", r.straight_above}}},
          {"links", {{"torso", r.torso_link}, {"head", r.head_link}, {"left", armJson(r.left)}, {"right", armJson(r.right)}}},
          {"sources", sources}};
}

}  // namespace capstack::scenario
