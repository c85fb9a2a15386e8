#include "capstack/perception/perception_config.hpp"

#include "capstack/scenario/json_values.hpp"
#include "capstack/scenario/scenario.hpp"

#include <filesystem>
#include <fstream>
#include <set>
#include <stdexcept>

namespace capstack::perception {

using nlohmann::json;
namespace fs = std::filesystem;

const char* roleName(Role r) {
  switch (r) {
    case Role::Obstacle: return "obstacle";
    case Role::Gaze: return "gaze";
    case Role::Grasp: return "grasp";
  }
  return "obstacle";
}

const char* targetModeName(TargetMode m) {
  switch (m) {
    case TargetMode::Object: return "object";
    case TargetMode::Operator: return "operator";
    case TargetMode::Blend: return "blend";
  }
  return "object";
}

std::optional<TargetMode> targetModeFromName(std::string_view name) {
  for (const TargetMode m : {TargetMode::Object, TargetMode::Operator, TargetMode::Blend})
    if (name == targetModeName(m)) return m;
  return std::nullopt;
}

double PerceptionConfig::tagSize(int id) const {
  const auto it = tag_sizes.find(id);
  return it == tag_sizes.end() ? default_tag_size : it->second;
}

const CameraConfig* PerceptionConfig::camera(const std::string& name) const {
  for (const auto& c : cameras)
    if (c.name == name) return &c;
  return nullptr;
}

const ObjectSpec* PerceptionConfig::objectForTag(int id) const {
  for (const auto& o : objects)
    if (o.tag == id) return &o;
  return nullptr;
}

DetectorConfig PerceptionConfig::detectorFor(const CameraConfig& camera) const {
  DetectorConfig d = detector;
  if (camera.min_tag_pixels) d.min_tag_pixels = camera.min_tag_pixels;  // the camera knows its view best
  return resolveDetectorConfig(d, camera.width, camera.height);
}

namespace {

Eigen::Isometry3d parseOffset(const json& j, const std::string& where) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  if (j.is_null()) return X;
  if (j.is_array()) {
    X.translation() = scenario::vec3(j, where);
    return X;
  }
  if (!j.is_object()) throw std::invalid_argument(where + ": expected [x, y, z] or {position, orientation}");
  if (j.contains("position")) X.translation() = scenario::vec3(j["position"], where + ".position");
  if (j.contains("orientation")) X.linear() = scenario::quat(j["orientation"], where + ".orientation").toRotationMatrix();
  return X;
}

int tagId(const json& j, const std::string& where) {
  const double v = scenario::number(j, where);
  if (v < 0.0 || v > 1e6 || v != static_cast<double>(static_cast<int>(v))) throw std::invalid_argument(where + ": expected a tag id >= 0");
  return static_cast<int>(v);
}

ObjectSpec parseObject(const json& j, const std::string& where_in) {
  if (!j.is_object()) throw std::invalid_argument(where_in + ": expected an object");
  ObjectSpec o;
  o.name = scenario::string(j, "name", where_in);
  const std::string where = where_in + "." + o.name;
  o.tag = tagId(j.value("tag", json()), where + ".tag");
  const std::string role = j.value("role", std::string("obstacle"));
  if (role == "obstacle") o.role = Role::Obstacle;
  else if (role == "gaze") o.role = Role::Gaze;
  else if (role == "grasp") o.role = Role::Grasp;
  else throw std::invalid_argument(where + ".role: unknown role '" + role + "' (obstacle, gaze, grasp)");
  if (j.contains("shape")) o.shape = scenario::parseShape(j["shape"], where + ".shape");
  o.X_TO = parseOffset(j.value("offset", json()), where + ".offset");
  if (j.contains("gaze_task")) o.gaze_task = scenario::string(j, "gaze_task", where);
  if (j.contains("reach_task")) o.reach_task = scenario::string(j, "reach_task", where);
  if (o.role == Role::Gaze && o.gaze_task.empty()) throw std::invalid_argument(where + ": a gaze object needs 'gaze_task'");
  if (o.role == Role::Grasp && o.reach_task.empty()) throw std::invalid_argument(where + ": a grasp object needs 'reach_task'");
  return o;
}

// "target_modes": {task: "object" | "operator" | "blend" | {"mode": ..., "weight": w}}; every task
// must be one an object of the map steers.
std::map<std::string, TargetModeSpec> parseTargetModes(const json& j, const std::vector<ObjectSpec>& objects) {
  std::map<std::string, TargetModeSpec> modes;
  if (j.is_null()) return modes;
  if (!j.is_object()) throw std::invalid_argument("perception.target_modes: expected {task: mode}");
  std::set<std::string> steered;
  for (const auto& o : objects) {
    if (o.role == Role::Obstacle) continue;
    if (!o.gaze_task.empty()) steered.insert(o.gaze_task);
    if (!o.reach_task.empty()) steered.insert(o.reach_task);
  }
  for (const auto& [task, v] : j.items()) {
    const std::string where = "perception.target_modes." + task;
    if (!steered.count(task)) throw std::invalid_argument(where + ": no gaze or grasp object of the map steers this task");
    TargetModeSpec spec;
    const json* mode = &v;
    if (v.is_object()) {
      for (auto it = v.begin(); it != v.end(); ++it)
        if (it.key() != "mode" && it.key() != "weight")
          throw std::invalid_argument(where + "." + it.key() + ": unknown field (expected mode, weight)");
      if (!v.contains("mode")) throw std::invalid_argument(where + ".mode: missing");
      mode = &v["mode"];
    }
    const auto m = mode->is_string() ? targetModeFromName(mode->get<std::string>()) : std::nullopt;
    if (!m) throw std::invalid_argument(where + ": expected \"object\", \"operator\" or \"blend\"");
    spec.mode = *m;
    if (v.is_object() && v.contains("weight")) {
      if (spec.mode != TargetMode::Blend) throw std::invalid_argument(where + ".weight: only for mode \"blend\"");
      spec.weight = scenario::number(v["weight"], where + ".weight");
      if (!(spec.weight >= 0.0 && spec.weight <= 1.0)) throw std::invalid_argument(where + ".weight: must be in [0, 1]");
    }
    modes[task] = spec;
  }
  return modes;
}

PerceptionConfig parseBody(const json& j, const model::RobotModel& model) {
  if (!j.is_object()) throw std::invalid_argument("perception: expected an object (or a file name)");
  PerceptionConfig c;
  c.detector = parseDetectorConfig(j.value("detector", json()), "perception.detector");
  c.tracking = parseTrackerConfig(j.value("tracking", json()), "perception.tracking");
  c.default_tag_size = scenario::numberOr(j, "tag_size", c.default_tag_size, "perception");
  if (!(c.default_tag_size > 0.0)) throw std::invalid_argument("perception.tag_size: must be > 0");
  if (j.contains("tag_sizes")) {
    if (!j["tag_sizes"].is_object()) throw std::invalid_argument("perception.tag_sizes: expected {\"id\": size}");
    for (const auto& [id, size] : j["tag_sizes"].items()) {
      int k = -1;
      try {
        k = tagId(json(std::stod(id)), "perception.tag_sizes." + id);
      } catch (const std::logic_error&) {
        throw std::invalid_argument("perception.tag_sizes." + id + ": the key must be a tag id");
      }
      const double s = scenario::number(size, "perception.tag_sizes." + id);
      if (!(s > 0.0)) throw std::invalid_argument("perception.tag_sizes." + id + ": must be > 0");
      c.tag_sizes[k] = s;
    }
  }
  c.max_reprojection_error = scenario::numberOr(j, "max_reprojection_error", c.max_reprojection_error, "perception");
  c.pose.ambiguity_ratio = scenario::numberOr(j, "ambiguity_ratio", c.pose.ambiguity_ratio, "perception");
  c.ignore_unknown_tags = scenario::boolOr(j, "ignore_unknown_tags", c.ignore_unknown_tags, "perception");
  const double budget = scenario::numberOr(j, "max_image_pixels", static_cast<double>(c.max_image_pixels), "perception");
  if (!(budget >= 1.0 && budget <= 268435456.0)) throw std::invalid_argument("perception.max_image_pixels: must be 1..268435456");
  c.max_image_pixels = static_cast<std::int64_t>(budget);
  const json& cams = j.value("cameras", json::array());
  if (!cams.is_array()) throw std::invalid_argument("perception.cameras: expected an array");
  std::set<std::string> names;
  for (const json& cj : cams) {
    c.cameras.push_back(parseCamera(cj, &model, "perception.cameras"));
    if (!names.insert(c.cameras.back().name).second)
      throw std::invalid_argument("perception.cameras: duplicate camera '" + c.cameras.back().name + "'");
    if (std::int64_t{c.cameras.back().width} * c.cameras.back().height > c.max_image_pixels)
      throw std::invalid_argument("perception.cameras." + c.cameras.back().name + ": width x height is over perception.max_image_pixels");
  }
  const json& objs = j.value("objects", json::array());
  if (!objs.is_array()) throw std::invalid_argument("perception.objects: expected an array");
  std::set<int> tags;
  std::set<std::string> object_names;
  for (const json& oj : objs) {
    c.objects.push_back(parseObject(oj, "perception.objects"));
    const auto& o = c.objects.back();
    if (!tags.insert(o.tag).second) throw std::invalid_argument("perception.objects: tag " + std::to_string(o.tag) + " is mapped twice");
    if (!object_names.insert(o.name).second) throw std::invalid_argument("perception.objects: duplicate object '" + o.name + "'");
  }
  c.target_modes = parseTargetModes(j.value("target_modes", json()), c.objects);
  return c;
}

}  // namespace

PerceptionConfig parsePerceptionConfig(const json& j, const model::RobotModel& model, const std::string& base_dir) {
  if (!j.is_string()) return parseBody(j, model);
  const fs::path rel(j.get<std::string>());
  const std::string path = rel.is_absolute() ? rel.string() : (fs::path(base_dir) / rel).lexically_normal().string();
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("perception: cannot open '" + path + "'");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::parse_error& e) {
    throw std::invalid_argument(path + ": malformed JSON: " + e.what());
  }
  try {
    return parseBody(doc, model);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
}

PerceptionConfig loadPerceptionConfig(const std::string& scenario_path, const model::RobotModel& model) {
  std::ifstream in(scenario_path);
  if (!in) throw std::invalid_argument(scenario_path + ": cannot open file");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::parse_error& e) {
    throw std::invalid_argument(scenario_path + ": malformed JSON: " + e.what());
  }
  if (!doc.is_object() || !doc.contains("perception")) return {};
  try {
    return parsePerceptionConfig(doc["perception"], model, fs::path(scenario_path).parent_path().string());
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(scenario_path + ": " + e.what());
  }
}

}  // namespace capstack::perception
