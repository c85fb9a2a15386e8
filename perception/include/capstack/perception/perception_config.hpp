#pragma once
// The perception part of a scenario (docs/configuration.md, "perception"): cameras, the detector,
// tag sizes, the object map (tag id → named object with a shape, an offset and a role) and the
// tracking parameters. Given inline in the scenario or as a path to a separate JSON file.

#include "capstack/geometry/shapes.hpp"
#include "capstack/model/robot_model.hpp"
#include "capstack/perception/camera.hpp"
#include "capstack/perception/object_tracker.hpp"
#include "capstack/perception/tag_detector.hpp"
#include "capstack/perception/tag_pose.hpp"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace capstack::perception {

enum class Role {
  Obstacle,  // enters the collision matrix against the robot's capsules
  Gaze,      // a gaze task (the head) tracks it
  Grasp,     // a position task (the wrist) reaches for it, a gaze task (the hand) turns to it
};
const char* roleName(Role r);

// Who steers a task that an object of the map names (docs/markers.md, "Object or operator"):
// Object — the tracked object, and a set_targets on the task is refused while it does; Operator —
// only the operator's set_targets (the object is tracked and reported, never written); Blend —
// (1 − weight) · the operator's last target + weight · the object's position.
enum class TargetMode { Object, Operator, Blend };
const char* targetModeName(TargetMode m);
std::optional<TargetMode> targetModeFromName(std::string_view name);  // "object", "operator", "blend"
struct TargetModeSpec {
  TargetMode mode = TargetMode::Object;
  double weight = 0.5;  // Blend: the object's share in [0, 1]
};

struct ObjectSpec {
  int tag = -1;
  std::string name;
  Role role = Role::Obstacle;
  geometry::Shape shape = geometry::Sphere{0.05};
  Eigen::Isometry3d X_TO = Eigen::Isometry3d::Identity();  // the object in the tag frame
  std::string gaze_task;   // Gaze: the gaze task; Grasp: optional hand gaze task
  std::string reach_task;  // Grasp: the position (or pose) task that reaches for the object
};

struct PerceptionConfig {
  std::vector<CameraConfig> cameras;
  DetectorConfig detector;
  double default_tag_size = 0.16;  // [m], edge of the black square
  std::map<int, double> tag_sizes;
  std::vector<ObjectSpec> objects;
  TrackerConfig tracking;
  // Per task named by a gaze or grasp object ("target_modes"); a task not listed: Object.
  std::map<std::string, TargetModeSpec> target_modes;
  PoseOptions pose;
  double max_reprojection_error = 3.0;  // [px] detections fitting worse are ignored
  bool ignore_unknown_tags = false;     // true: tags not in the object map are not reported
  std::int64_t max_image_pixels = std::int64_t{1} << 24;  // images declaring more are refused undecoded

  double tagSize(int id) const;
  const CameraConfig* camera(const std::string& name) const;
  const ObjectSpec* objectForTag(int id) const;
  // The detector settings for `camera`'s images (its min_tag_pixels, then resolveDetectorConfig).
  DetectorConfig detectorFor(const CameraConfig& camera) const;
  bool empty() const { return cameras.empty(); }
};

// `j` is the "perception" value of a scenario: an object or a path (relative to `base_dir`) to a
// JSON file holding one. `model` resolves camera links. Throws std::invalid_argument naming the
// field.
PerceptionConfig parsePerceptionConfig(const nlohmann::json& j, const model::RobotModel& model, const std::string& base_dir);

// The "perception" section of the scenario file at `scenario_path`, or an empty config when it has
// none. Errors name the file.
PerceptionConfig loadPerceptionConfig(const std::string& scenario_path, const model::RobotModel& model);

}  // namespace capstack::perception
