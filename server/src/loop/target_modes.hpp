#pragma once
// Object or operator (docs/markers.md): every task a gaze or grasp object of the perception map
// names has a mode — "object" (the tracked object steers it; an operator's set_targets on it is
// refused while it does), "operator" (only set_targets steers it; the object is tracked and
// reported, never written), "blend" (target = (1 − w) · the operator's last target + w · the
// object's position, velocities likewise). Control-thread state of the loop.

#include "capstack/perception/perception_config.hpp"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace capstack::server {

struct TaskMode {
  std::string task;
  perception::TargetMode mode = perception::TargetMode::Object;
  double weight = 0.5;
  std::vector<std::size_t> objects;  // the map's objects that name the task
  // Blend: the operator's part, from the last set_targets (or the task's target when the blend
  // began); has_operator false until then.
  bool has_operator = false;
  Eigen::Vector3d operator_position = Eigen::Vector3d::Zero(), operator_velocity = Eigen::Vector3d::Zero();
  int last_object = -1;  // the object that wrote the task last (its position stays in a blend when it goes stale)
  int steered_by = -1;   // the object writing the task this tick (-1: none; set_targets is refused in mode object otherwise)
  int reported = -1;     // steered_by as last reported by the target_steering event
};

// One entry per task named by a gaze or grasp object, in the map's order, with the configured modes.
std::vector<TaskMode> makeTaskModes(const perception::PerceptionConfig& config);

// The target the object at (p, v) gives a task in `mode`'s blend: (1 − w) · operator + w · object.
inline void blendTarget(const TaskMode& mode, const Eigen::Vector3d& p, const Eigen::Vector3d& v, Eigen::Vector3d& p_out,
                        Eigen::Vector3d& v_out) {
  const double w = mode.weight;
  p_out = (1.0 - w) * mode.operator_position + w * p;
  v_out = (1.0 - w) * mode.operator_velocity + w * v;
}

}  // namespace capstack::server
