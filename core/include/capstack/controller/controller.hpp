#pragma once
// The controller: owns the model, the collision matrix, the stack and the solver, and runs one
// control tick: kinematics → collision update → task preparation (errors, closest points, lazily)
// → rows → hierarchical solve → q += q̇ Δt → clamp to the joint limits (last line of defence).
// The commanded q̇ is continuous: the joint-limit task bounds |q̇ − q̇_prev| ≤ a_max Δt, so the
// tasks see the previous command in their context. A hold (e-stop, watchdog, failed solve) is
// the one exception: it commands q̇ = 0 at once.
// tick() neither allocates nor throws once the stack is unchanged since the previous tick (an
// edited stack re-sizes the solver on the next tick, which allocates once).

#include "capstack/collision/collision_matrix.hpp"
#include "capstack/controller/stack.hpp"
#include "capstack/kinematics/kinematics.hpp"
#include "capstack/model/robot_model.hpp"
#include "capstack/solver/hqp.hpp"

#include <cstdint>
#include <vector>

namespace capstack::controller {

struct ControllerOptions {
  // The iteration cap bounds a tick's worst case (a rare degenerate solve ends at the cap with the
  // defined MaxIterations outcome, retried once cold): 150 keeps it near 1 ms on the demo robot.
  solver::HqpOptions solver = [] {
    solver::HqpOptions o;
    o.max_iterations = 150;
    return o;
  }();
  bool clamp_to_limits = true;
};

// Wall-clock time of each phase of the last tick [s].
struct TickTiming {
  double kinematics = 0.0;  // forward kinematics and capsule placement
  double distances = 0.0;   // task preparation: errors and (lazy) closest points
  double assembly = 0.0;    // Jacobians and rows
  double solve = 0.0;       // hierarchical QP
  double integrate = 0.0;   // q += q̇ Δt and clamping
  double total = 0.0;
};

// Where a task's rows went in the last tick's problem.
struct TaskRows {
  const tasks::Task* task = nullptr;
  int level = 0;
  int first_row = 0;
  int rows = 0;
};

struct TickReport {
  std::uint64_t tick = 0;
  solver::Status status = solver::Status::Solved;
  int iterations = 0;
  bool held = false;  // q̇ forced to zero (hold requested, or the solve failed)
  TickTiming timing;
  std::uint64_t pairs_evaluated = 0, pairs_culled = 0;
};

class Controller {
 public:
  // The collision matrix must have been built for `model`.
  Controller(model::RobotModel model, collision::CollisionMatrix collisions, ControllerOptions options = {});
  Controller(const Controller&) = delete;  // tasks keep references into the collision matrix
  Controller& operator=(const Controller&) = delete;

  const model::RobotModel& model() const { return model_; }
  collision::CollisionMatrix& collisions() { return collisions_; }
  const collision::CollisionMatrix& collisions() const { return collisions_; }
  Stack& stack() { return stack_; }
  const Stack& stack() const { return stack_; }

  // Set q (size nq, finite; clamped into the limits) and refresh kinematics. False on bad input.
  bool setConfiguration(const Eigen::VectorXd& q);
  // A measured configuration (a robot driver's joint positions) for the next tick. Unlike
  // setConfiguration it keeps the last command q̇, so the acceleration bounds stay continuous.
  // No allocation; false on bad input.
  bool setMeasuredConfiguration(const Eigen::VectorXd& q);
  // After a tick: q is the configuration for the next tick (q_tick + q̇ Δt, clamped), q̇ the command.
  const Eigen::VectorXd& q() const { return q_; }
  const Eigen::VectorXd& qdot() const { return qdot_; }
  // The configuration the last tick's kinematics, collision results and rows describe: what a
  // consumer needs beside them to see one instant (q() has already moved on by q̇ Δt).
  const Eigen::VectorXd& tickConfiguration() const { return q_tick_; }
  const kinematics::KinematicsData& kinematics() const { return kin_; }
  // The home configuration (reset target, posture reference "home"); the neutral one by default.
  bool setHome(const Eigen::VectorXd& q);
  const Eigen::VectorXd& home() const { return home_; }

  // While held, every tick still evaluates and solves but commands q̇ = 0 (e-stop, watchdog).
  void setHold(bool hold) { hold_ = hold; }
  bool held() const { return hold_; }

  // One control step of dt seconds (dt > 0 and finite; otherwise the tick holds).
  const TickReport& tick(double dt);
  const TickReport& lastReport() const { return report_; }
  const solver::HqpSolution& solution() const { return solution_; }
  const solver::HqpProblem& problem() const { return problem_; }
  const std::vector<TaskRows>& taskRows() const { return task_rows_; }

 private:
  void resizeForStack();

  model::RobotModel model_;
  collision::CollisionMatrix collisions_;
  ControllerOptions options_;
  Stack stack_;
  kinematics::KinematicsData kin_;
  solver::HqpSolver solver_;
  solver::HqpProblem problem_;
  solver::HqpSolution solution_;
  std::vector<TaskRows> task_rows_;
  std::uint64_t sized_for_version_ = ~std::uint64_t{0};
  Eigen::VectorXd q_, qdot_, home_, q_tick_;
  bool hold_ = false;
  TickReport report_;
};

}  // namespace capstack::controller
