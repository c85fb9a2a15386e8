#pragma once
// A scenario written from a URDF (capstack-init, capstack-server --urdf; docs/robots.md): joint
// limits, self-collision avoidance, a pose task per kinematic chain tip, posture, and the home
// from an SRDF group_state when there is one.

#include "capstack/model/robot_model.hpp"
#include "capstack/retargeting/retargeter.hpp"

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

namespace capstack::scenario {

// The tips of the robot's kinematic chains (docs/robots.md, "Chain tips"). A moving joint is a
// revolute, continuous or prismatic joint that is not a mimic. From every leaf link, walking up:
// at each branching link (two or more child sub-trees with a non-fixed joint) whose sub-chain
// towards the leaf has fewer moving joints than the branching link has above it, the leaf's tip
// moves up to the branching link (a gripper's fingers, a hand's fingers collapse onto the hand).
// Tips reached by several leaves with the same moving joints become those leaves' deepest common
// link. Tips are kept when their chain has at least half the moving joints of the longest chain,
// and are not an ancestor of another tip.
struct ChainTip {
  std::string link;
  int joints = 0;  // moving joints from the root
};
std::vector<ChainTip> detectChainTips(const model::RobotModel& model);

// The retargeter's links on two arm chains: the pair of tips whose chains split at a common link
// (the torso) with the most moving joints below it on the shorter arm (at least 3). Shoulder: the
// link the first of those joints moves; elbow: the middle one's; wrist: the last one's. Left is
// the arm whose tip lies towards +y of the torso at `q`. Empty with `reason` when no such pair.
struct SkeletonMapping {
  std::optional<retargeting::RetargetConfig> links;  // torso_link, head_link, left, right
  std::string left_tip, right_tip;
  std::string reason;
};
SkeletonMapping mapSkeletonOntoChains(const model::RobotModel& model, const std::vector<std::string>& tips, const Eigen::VectorXd& q);

struct InitOptions {
  std::string srdf;                       // "" none: disabled pairs are generated at load
  std::string capsules;                   // robot.capsules; "": fitted to the collision geometry at load
  std::vector<std::string> tips;          // empty: the SRDF's end effectors, else detectChainTips
  std::string group_state;                // "": the SRDF's first group_state
  model::PackageMap packages;             // robot.packages
  std::vector<std::string> package_path;  // robot.package_path (ROS_PACKAGE_PATH-style)
  // Paths written relative to this directory (where the scenario file goes); "" absolute.
  std::string scenario_dir;
};

struct InitResult {
  nlohmann::json scenario;
  std::vector<std::string> tips;
  std::string tips_from;   // "--tips", "SRDF end_effector" or "detected"
  std::string home_from;   // "SRDF group_state 'NAME'" or "neutral (0 clamped into the limits)"
  std::vector<std::string> notes;
};

// Throws model::ModelError naming the file (URDF/SRDF) or the option (--tips, --group-state).
InitResult initScenario(const std::string& urdf_path, const InitOptions& options);

// ROS_PACKAGE_PATH-style directories to a package map: each entry is the package named like its
// folder, and each of its sub-folders the package named like the sub-folder. `packages` wins,
// then earlier entries.
model::PackageMap packagesFromSearchPath(const std::vector<std::string>& dirs, model::PackageMap packages);

}  // namespace capstack::scenario
