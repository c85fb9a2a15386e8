#pragma once
// The scenario's "skeleton" section (docs/configuration.md): which multi-point task body-tracker
// frames drive, the retargeter's parameters, and each tracker source's axis convention.

#include "capstack/retargeting/retargeter.hpp"

#include <nlohmann/json.hpp>

#include <map>
#include <string>
#include <vector>

namespace capstack::scenario {

struct SkeletonSource {
  bool has_axes = false;  // false: the frame format's default convention
  retargeting::AxisConvention axes;
  bool mirror = false;    // selfie view: swap left and right
};

struct SkeletonSetup {
  // false: skeleton commands are refused with `disabled_reason` (a robot without two arms the
  // section can be mapped onto, or "enabled": false).
  bool enabled = true;
  std::string disabled_reason;
  // The multi_point task the targets drive; its points named left_elbow, left_wrist, right_elbow,
  // right_wrist (any subset) get the targets. It should sit below the collision level.
  std::string task = "skeleton";
  std::string gaze_task;  // a gaze task driven by the operator's head direction; empty: none
  // Frame tasks re-held at their current pose while skeleton frames drive the robot, so that
  // their old targets do not pull against the skeleton in its null space.
  std::vector<std::string> yield;
  // Which robot pose the targets are relative to: "home" (the torso and shoulders at the home
  // configuration: targets do not move with the robot's own torso motion) or "current".
  bool relative_to_current = false;
  retargeting::RetargetConfig retarget;
  std::map<std::string, SkeletonSource> sources;
};

// `j` over `base`: fields not given keep base's values. Throws std::invalid_argument naming
// `where` and the field on unknown fields or invalid values.
SkeletonSetup parseSkeletonSetup(const nlohmann::json& j, SkeletonSetup base, const std::string& where);
nlohmann::json toJson(const SkeletonSetup& s);

}  // namespace capstack::scenario
