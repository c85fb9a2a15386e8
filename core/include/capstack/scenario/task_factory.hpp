#pragma once
// Tasks from JSON specs (docs/configuration.md, "Task specs"), shared by scenario files and the
// server's stack commands, and the inverse: a task's spec and live parameters as JSON.

#include "capstack/controller/controller.hpp"
#include "capstack/tasks/task.hpp"

#include <nlohmann/json.hpp>

#include <memory>

namespace capstack::scenario {

// Throws std::invalid_argument naming the task and field on an unknown type, link or joint, a
// missing or invalid field, or a field the task's type does not take ("unknown field"). Frame
// tasks start holding the controller's current pose unless the spec gives a target.
std::shared_ptr<tasks::Task> makeTask(const nlohmann::json& spec, const controller::Controller& controller);

// Apply a parameter update {gain?, damping?, target?, weights?, reference?, ...} to a task: the
// fields of its spec that can change (not name, type, link, offset, axis, origin, points).
// All-or-nothing: throws std::invalid_argument and changes nothing when any field is invalid or
// unknown. Errors name fields as `where`.field (default: "task '<name>'"). Returns whether any
// parameter changed (false for values equal to the current ones).
bool updateTask(tasks::Task& task, const nlohmann::json& params, const controller::Controller& controller,
                const std::string& where = {});

// The task's current description: name, type, gain, damping, error and its targets.
nlohmann::json describeTask(const tasks::Task& task, const model::RobotModel& model);

}  // namespace capstack::scenario
