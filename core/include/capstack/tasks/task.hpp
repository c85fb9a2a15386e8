#pragma once
// A task turns the current model and collision state into rows  l ≤ a·q̇ ≤ u  of one solver
// level. Tasks are configured at construction and between ticks (targets, gains); in a tick they
// only read the context and write rows, without allocating.

#include "capstack/collision/collision_matrix.hpp"
#include "capstack/kinematics/kinematics.hpp"
#include "capstack/model/robot_model.hpp"
#include "capstack/solver/hqp.hpp"

#include <Eigen/Core>

#include <string>

namespace capstack::tasks {

// What a task may read in a tick. Kinematics are up to date for q; the collision matrix has been
// updated for this tick and evaluates pairs lazily on request.
struct TaskContext {
  const model::RobotModel& model;
  const kinematics::KinematicsData& kin;
  collision::CollisionMatrix& collisions;
  const Eigen::VectorXd& q;
  double dt;  // control period [s], > 0
};

class Task {
 public:
  explicit Task(std::string name) : name_(std::move(name)) {}
  virtual ~Task() = default;
  Task(const Task&) = delete;
  Task& operator=(const Task&) = delete;

  const std::string& name() const { return name_; }
  virtual const char* kind() const = 0;  // "position", "pose", "collision", ...
  virtual int maxRows() const = 0;       // the most rows addRows() can add

  // First phase of a tick: compute what the rows need (errors, distances). Default: nothing.
  virtual void prepare(TaskContext& /*ctx*/) {}
  // Second phase: append this task's rows to `level`. Returns the rows added.
  virtual int addRows(TaskContext& ctx, solver::Level& level) = 0;

  // Norm of the task error after the last prepare() (m, rad or a mix for pose), for monitoring.
  double error() const { return error_; }

  // Gain k of the first-order convergence  ė = −k e  [1/s]. setGain rejects k < 0 or non-finite.
  double gain() const { return gain_; }
  bool setGain(double k);

  // Damping (Tikhonov weight) this task asks of its level; the level uses the largest of its
  // tasks'. Bounds velocities near singularities at the price of tracking. Rejects < 0, non-finite.
  double damping() const { return damping_; }
  bool setDamping(double mu);

 protected:
  double error_ = 0.0;
  double gain_ = 1.0;
  double damping_ = 0.0;

 private:
  std::string name_;
};

}  // namespace capstack::tasks
