#include "capstack/controller/controller.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace capstack::controller {
namespace {

using Clock = std::chrono::steady_clock;

double seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

}  // namespace

Controller::Controller(model::RobotModel model, collision::CollisionMatrix collisions, ControllerOptions options)
    : model_(std::move(model)), collisions_(std::move(collisions)), options_(options), kin_(model_),
      solver_(options.solver), q_(model_.neutralConfiguration()), qdot_(Eigen::VectorXd::Zero(model_.nq)),
      home_(q_), q_tick_(q_) {
  kinematics::forwardKinematics(model_, kin_, q_);
}

bool Controller::setConfiguration(const Eigen::VectorXd& q) {
  if (q.size() != model_.nq || !q.allFinite()) return false;
  q_ = q.cwiseMax(model_.q_lower).cwiseMin(model_.q_upper);
  qdot_.setZero();
  q_tick_ = q_;
  kinematics::forwardKinematics(model_, kin_, q_);
  return true;
}

bool Controller::setMeasuredConfiguration(const Eigen::VectorXd& q) {
  if (q.size() != model_.nq || !q.allFinite()) return false;
  q_ = q.cwiseMax(model_.q_lower).cwiseMin(model_.q_upper);
  return true;
}

bool Controller::setHome(const Eigen::VectorXd& q) {
  if (q.size() != model_.nq || !q.allFinite()) return false;
  home_ = q.cwiseMax(model_.q_lower).cwiseMin(model_.q_upper);
  return true;
}

void Controller::resizeForStack() {
  std::vector<Eigen::Index> capacity;
  std::size_t tasks = 0;
  for (const auto& level : stack_.levels()) {
    Eigen::Index rows = 0;
    for (const auto& t : level) rows += t->maxRows();
    capacity.push_back(std::max<Eigen::Index>(rows, 1));
    tasks += level.size();
  }
  problem_ = solver::HqpProblem(model_.nq, capacity);
  solver_.reserve(problem_);
  solution_ = solver_.makeSolution();
  task_rows_.assign(tasks, {});
  sized_for_version_ = stack_.version();
}

const TickReport& Controller::tick(double dt) {
  if (sized_for_version_ != stack_.version()) resizeForStack();
  const Clock::time_point t0 = Clock::now();
  ++report_.tick;
  const bool valid_dt = std::isfinite(dt) && dt > 0.0;
  const double step = valid_dt ? dt : 1e-3;

  q_tick_ = q_;
  kinematics::forwardKinematics(model_, kin_, q_tick_);
  collisions_.update(kin_);
  const Clock::time_point t1 = Clock::now();

  tasks::TaskContext ctx{model_, kin_, collisions_, q_tick_, qdot_, step};
  for (const auto& level : stack_.levels())
    for (const auto& t : level) t->prepare(ctx);
  const Clock::time_point t2 = Clock::now();

  std::size_t ti = 0;
  for (std::size_t li = 0; li < stack_.levels().size(); ++li) {
    solver::Level& level = problem_.levels[li];
    level.clear();
    level.damping = 0.0;
    for (const auto& t : stack_.levels()[li]) {
      const int first = static_cast<int>(level.rows());
      const int rows = t->addRows(ctx, level);
      level.damping = std::max(level.damping, t->damping());
      task_rows_[ti++] = {t.get(), static_cast<int>(li), first, rows};
    }
  }
  const Clock::time_point t3 = Clock::now();

  report_.status = solver_.solve(problem_, solution_);
  report_.iterations = solution_.iterations;
  const Clock::time_point t4 = Clock::now();

  const bool failed = report_.status == solver::Status::InvalidInput || report_.status == solver::Status::NumericalFailure;
  report_.held = hold_ || failed || !valid_dt;
  if (report_.held) {
    qdot_.setZero();
  } else {
    qdot_ = solution_.x;
    // The top level's variable bounds are the joints' physical limits (position, velocity,
    // acceleration): the solver meets them to its feasibility tolerance, the command exactly.
    if (!problem_.levels.empty()) {
      const solver::Level& top = problem_.levels.front();
      for (Eigen::Index r = 0; r < top.rows(); ++r)
        if (const Eigen::Index v = top.unitIndex(r); v >= 0 && top.lower(r) <= top.upper(r))
          qdot_[v] = std::clamp(qdot_[v], top.lower(r), top.upper(r));
    }
  }
  q_ = q_tick_ + qdot_ * step;
  if (options_.clamp_to_limits) q_ = q_.cwiseMax(model_.q_lower).cwiseMin(model_.q_upper);
  const Clock::time_point t5 = Clock::now();

  report_.pairs_evaluated = collisions_.tickCounters().evaluated;
  report_.pairs_culled = collisions_.tickCounters().culled;
  report_.timing = {seconds(t0, t1), seconds(t1, t2), seconds(t2, t3), seconds(t3, t4), seconds(t4, t5), seconds(t0, t5)};
  return report_;
}

}  // namespace capstack::controller
