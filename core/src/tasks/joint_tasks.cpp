#include "capstack/tasks/joint_tasks.hpp"

#include <algorithm>
#include <cmath>

namespace capstack::tasks {

JointLimitTask::JointLimitTask(std::string name, const model::RobotModel& model, double velocity_scale)
    : Task(std::move(name)), lower_(model.nq), upper_(model.nq) {
  gain_ = 1.0;
  if (!setVelocityScale(velocity_scale)) velocity_scale_ = 1.0;
}

bool JointLimitTask::setVelocityScale(double s) {
  if (!(s > 0.0 && s <= 1.0)) return false;
  velocity_scale_ = s;
  return true;
}

void JointLimitTask::prepare(TaskContext& ctx) {
  const double k = std::max(gain_, 1.0);
  error_ = 0.0;
  for (Eigen::Index i = 0; i < lower_.size(); ++i) {
    const double q = ctx.q[i];
    const double vmax = velocity_scale_ * ctx.model.v_max[i];
    const double amax = ctx.model.a_max[i];
    const double room_up = ctx.model.q_upper[i] - q, room_down = q - ctx.model.q_lower[i];
    double lo = std::max({-room_down / (k * ctx.dt), -vmax, -brakingSpeed(room_down, amax, ctx.dt)});
    double hi = std::min({room_up / (k * ctx.dt), vmax, brakingSpeed(room_up, amax, ctx.dt)});
    // Beyond a limit both bounds move back inside; keep them ordered.
    if (lo > hi) {
      if (room_up < 0.0) lo = hi;
      else hi = lo;
    }
    const double step = amax * ctx.dt, prev = ctx.qdot[i];
    lower_[i] = std::clamp(lo, prev - step, prev + step);
    upper_[i] = std::clamp(hi, prev - step, prev + step);
    error_ = std::max({error_, -room_down, -room_up});
  }
}

int JointLimitTask::addRows(TaskContext& /*ctx*/, solver::Level& level) {
  int rows = 0;
  for (Eigen::Index i = 0; i < lower_.size(); ++i) rows += level.addBound(i, lower_[i], upper_[i]) >= 0;
  return rows;
}

PostureTask::PostureTask(std::string name, const model::RobotModel& model)
    : Task(std::move(name)), weights_(Eigen::VectorXd::Ones(model.nq)), q_ref_(model.neutralConfiguration()),
      row_(Eigen::RowVectorXd::Zero(model.nq)), hold_(model.nq), q_prev_(model.nq), e_(model.nq), moved_(model.nq),
      e_ref_(model.nq) {
  gain_ = 0.0;
}

bool PostureTask::setStall(const StallSettings& s) {
  if (!s.valid()) return false;
  stall_ = s;
  if (!s.on()) hold_.reset();
  return true;
}

bool PostureTask::setWeights(const Eigen::VectorXd& w) {
  if (w.size() != weights_.size() || !w.allFinite() || (w.array() < 0.0).any()) return false;
  weights_ = w;
  return true;
}

bool PostureTask::setReference(const Eigen::VectorXd& q_ref) {
  if (q_ref.size() != q_ref_.size() || !q_ref.allFinite()) return false;
  q_ref_ = q_ref;
  return true;
}

void PostureTask::prepare(TaskContext& ctx) {
  e_ = weights_.cwiseProduct(q_ref_ - ctx.q);
  error_ = e_.norm();
  if (!seen_) q_prev_ = ctx.q, seen_ = true;
  if (stall_.on()) {
    moved_ = weights_.cwiseProduct(ctx.q - q_prev_);
    hold_.update(e_, moved_, moved_.norm(), gain_, ctx.qdot.squaredNorm() > 0.0, ctx.dt, stall_, e_ref_);
  } else {
    e_ref_ = e_;
  }
  q_prev_ = ctx.q;
}

int PostureTask::addRows(TaskContext& /*ctx*/, solver::Level& level) {
  int rows = 0;
  for (Eigen::Index i = 0; i < weights_.size(); ++i) {
    if (weights_[i] == 0.0) continue;
    row_.setZero();
    row_[i] = weights_[i];
    rows += level.addEquality(row_, gain_ * e_ref_[i]) >= 0;
  }
  return rows;
}

}  // namespace capstack::tasks
