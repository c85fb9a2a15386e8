#pragma once
// A task turns the current model and collision state into rows  l ≤ a·q̇ ≤ u  of one solver
// level. Tasks are configured at construction and between ticks (targets, gains); in a tick they
// only read the context and write rows, without allocating.

#include "capstack/collision/collision_matrix.hpp"
#include "capstack/kinematics/kinematics.hpp"
#include "capstack/model/robot_model.hpp"
#include "capstack/solver/hqp.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <string>

namespace capstack::tasks {

// What a task may read in a tick. Kinematics are up to date for q; the collision matrix has been
// updated for this tick and evaluates pairs lazily on request.
struct TaskContext {
  const model::RobotModel& model;
  const kinematics::KinematicsData& kin;
  collision::CollisionMatrix& collisions;
  const Eigen::VectorXd& q;
  const Eigen::VectorXd& qdot;  // the previous tick's command (zero after a hold or a reset)
  double dt;                    // control period [s], > 0
};

// The largest speed towards a limit `room` ≥ 0 away (a joint limit, a pair's d_s) from which the
// motion still stops before it, braking at `a` per tick of `dt`: v Δt + v²/(2a) ≤ room (the left
// Riemann sum of the braking ramp is at most v Δt longer than its integral v²/(2a)); after
// Del Prete, RA-L 2018. Negative room counts as 0.
inline double brakingSpeed(double room, double a, double dt) {
  return -a * dt + std::sqrt(a * a * dt * dt + 2.0 * a * std::max(room, 0.0));
}

inline constexpr double kDefaultMaxSpeed = 1.0;         // [m/s], a brisk human hand
inline constexpr double kDefaultMaxAngularSpeed = 2.0;  // [rad/s]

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

  // Bounds on the feedback term  k e  of the task-space reference  v* + k e  of the tasks that
  // have one (position, orientation, pose, multi-point, gaze): its linear part is scaled down to
  // at most max_speed [m/s], its angular part to max_angular_speed [rad/s], keeping the
  // direction. A target far away or inside an obstacle then asks for a bounded speed instead of
  // k times its distance; a feed-forward velocity v*, a speed the client asked for, is added as
  // it is, so a target moving at a known velocity is tracked without lag.
  // setSpeedLimits rejects values ≤ 0 or NaN; +infinity means no limit.
  double maxSpeed() const { return max_speed_; }
  double maxAngularSpeed() const { return max_angular_speed_; }
  bool setSpeedLimits(double linear, double angular);

 protected:
  static Eigen::Vector3d saturate(const Eigen::Vector3d& v, double limit) {
    const double n = v.norm();
    return n > limit ? Eigen::Vector3d(v * (limit / n)) : v;
  }

  double error_ = 0.0;
  double gain_ = 1.0;
  double damping_ = 0.0;
  double max_speed_ = kDefaultMaxSpeed;
  double max_angular_speed_ = kDefaultMaxAngularSpeed;

 private:
  std::string name_;
};

}  // namespace capstack::tasks
