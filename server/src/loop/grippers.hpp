#pragma once
// The scenario's "grippers" section (docs/configuration.md, "Grippers"): which joints the
// `gripper` command of a hand drives, and through which posture task. Value 0 puts each joint at
// its "open" position, 1 at its "closed" one, linearly between; the posture task's reference for
// those joints is set, so the motion goes through the stack (joint limits, collision avoidance,
// holds) like every other. A hand without an entry gets its gripper commands as events only.

#include "capstack/scenario/scenario.hpp"

#include <string>
#include <vector>

namespace capstack::server {

struct GripperJoint {
  std::string name;
  int q_index = -1;
  double open = 0.0, closed = 0.0;
};

struct Gripper {
  std::string hand;     // the hand's task, the command's "task"
  std::string posture;  // the posture task whose reference the joints' positions go to
  std::vector<GripperJoint> joints;
  double position(const GripperJoint& j, double value) const { return j.open + value * (j.closed - j.open); }
};

using GripperSetup = std::vector<Gripper>;

// Reads the scenario file's grippers section against the loaded scenario (its model and stack).
// Throws std::invalid_argument naming the file and field: an unknown hand task, joint or posture
// task, a position outside the joint's limits, an unknown field.
GripperSetup loadGripperSetup(const scenario::Scenario& scenario);
GripperSetup parseGripperSetup(const nlohmann::json& section, const scenario::Scenario& scenario, const std::string& where);

const Gripper* findGripper(const GripperSetup& setup, const std::string& hand);

}  // namespace capstack::server
