#include "capstack/tasks/collision_avoidance_task.hpp"

#include <limits>

namespace capstack::tasks {

CollisionAvoidanceTask::CollisionAvoidanceTask(std::string name, const model::RobotModel& model,
                                               const collision::CollisionMatrix& collisions, Options options)
    : Task(std::move(name)), options_(options), Ja_(3, model.nq), Jb_(3, model.nq), row_(model.nq),
      all_pairs_(&collisions.pairs()) {
  selectPairs(*all_pairs_);
}

void CollisionAvoidanceTask::selectPairs(const std::vector<collision::Pair>& all) {
  pairs_.clear();
  for (int k = 0; k < static_cast<int>(all.size()); ++k) {
    const bool object = all[static_cast<std::size_t>(k)].isObjectPair();
    if ((object && options_.object_pairs) || (!object && options_.self_pairs)) pairs_.push_back(k);
  }
  row_pair_.assign(pairs_.size(), -1);
}

void CollisionAvoidanceTask::setOptions(const Options& o) {
  options_ = o;
  selectPairs(*all_pairs_);  // a collision matrix's pair list never changes after construction
}

void CollisionAvoidanceTask::prepare(TaskContext& ctx) {
  min_distance_ = std::numeric_limits<double>::infinity();
  double worst = std::numeric_limits<double>::infinity();
  for (const int k : pairs_) {
    if (!ctx.collisions.isLive(k)) continue;
    const collision::PairResult& r = ctx.collisions.evaluate(k);
    if (r.culled) continue;
    min_distance_ = std::min(min_distance_, r.distance);
    worst = std::min(worst, r.distance - ctx.collisions.params(k).d_s);
  }
  error_ = std::isfinite(worst) ? worst : 0.0;
}

int CollisionAvoidanceTask::addRows(TaskContext& ctx, solver::Level& level) {
  rows_ = 0;
  const auto& capsules = ctx.collisions.capsules();
  for (const int k : pairs_) {
    if (!ctx.collisions.isLive(k)) continue;
    const collision::PairResult& r = ctx.collisions.result(k);
    const collision::PairParams& p = ctx.collisions.params(k);
    if (!r.evaluated || r.culled || r.distance >= p.d_i) continue;
    const collision::Pair& pair = (*all_pairs_)[static_cast<std::size_t>(k)];
    kinematics::pointJacobianLinear(ctx.model, ctx.kin, capsules[static_cast<std::size_t>(pair.a)].link, r.p_WA, Ja_);
    row_.noalias() = r.nhat_BA_W.transpose() * Ja_;
    double bound = -p.epsilon * (r.distance - p.d_s) / (p.d_i - p.d_s);
    if (pair.isObjectPair()) {
      if (options_.use_object_velocity)
        bound += r.nhat_BA_W.dot(ctx.collisions.objects()[static_cast<std::size_t>(pair.object)].v_WO);
    } else {
      kinematics::pointJacobianLinear(ctx.model, ctx.kin, capsules[static_cast<std::size_t>(pair.b)].link, r.p_WB, Jb_);
      row_.noalias() -= r.nhat_BA_W.transpose() * Jb_;
    }
    if (level.addRow(row_, bound, solver::kInf) < 0) break;
    row_pair_[static_cast<std::size_t>(rows_++)] = k;
  }
  return rows_;
}

}  // namespace capstack::tasks
