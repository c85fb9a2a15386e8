#pragma once
// Locked joints (scenario robot.locked_joints / robot.active_joints).

#include "capstack/model/robot_model.hpp"

#include <map>
#include <string>

namespace capstack::model {

// Lock joints at fixed values: each named independent joint (and every mimic joint following it)
// becomes a fixed joint at that value, so it leaves q and costs nothing per tick; the model is then
// the one a URDF with those joints written as fixed would give. Throws ModelError naming the joint
// when it is unknown, fixed, a mimic joint, or the value is outside its limits.
void lockJoints(RobotModel& model, const std::map<std::string, double>& values);

}  // namespace capstack::model
