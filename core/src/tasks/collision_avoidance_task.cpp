#include "capstack/tasks/collision_avoidance_task.hpp"

#include <cmath>
#include <limits>

namespace capstack::tasks {

// The share of a row's one-tick reach that the bound may demand: the joints' windows are shared
// with the other rows and cut by velocity and position limits.
constexpr double kReachShare = 0.9;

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

bool CollisionAvoidanceTask::setOptions(const Options& o) {
  if (!(o.braking_share > 0.0 && o.braking_share <= 1.0)) return false;
  options_ = o;
  selectPairs(*all_pairs_);  // a collision matrix's pair list never changes after construction
  return true;
}

void CollisionAvoidanceTask::prepare(TaskContext& ctx) {
  min_distance_ = std::numeric_limits<double>::infinity();
  double worst = std::numeric_limits<double>::infinity();
  // The broad phase's candidates: the other live pairs are culled and cannot give a row.
  for (const int k : ctx.collisions.candidates()) {
    if (!covers(ctx.collisions, k)) continue;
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
  for (const int k : ctx.collisions.candidates()) {
    if (!covers(ctx.collisions, k)) continue;
    const collision::PairResult& r = ctx.collisions.result(k);
    const collision::PairParams& p = ctx.collisions.params(k);
    if (!r.evaluated || r.culled || r.distance >= p.d_i) continue;
    const collision::Pair& pair = (*all_pairs_)[static_cast<std::size_t>(k)];
    kinematics::pointJacobianLinear(ctx.model, ctx.kin, capsules[static_cast<std::size_t>(pair.a)].link, r.p_WA, Ja_);
    row_.noalias() = r.nhat_BA_W.transpose() * Ja_;
    double v_B = 0.0;
    if (pair.isObjectPair()) {
      if (options_.use_object_velocity) v_B = r.nhat_BA_W.dot(ctx.collisions.objects()[static_cast<std::size_t>(pair.object)].v_WO);
    } else {
      kinematics::pointJacobianLinear(ctx.model, ctx.kin, capsules[static_cast<std::size_t>(pair.b)].link, r.p_WB, Jb_);
      row_.noalias() -= r.nhat_BA_W.transpose() * Jb_;
    }
    const double gap = r.distance - p.d_s;
    // How fast the joints' acceleration limits let this row's value change: Σ |rowᵢ| a_max,ᵢ.
    const double capacity = row_.cwiseAbs().dot(ctx.model.a_max.transpose());
    // The damper, capped where stopping in time needs it; below d_s both push apart (≤ 0).
    const double approach =
        std::min(p.epsilon * gap / (p.d_i - p.d_s), brakingSpeed(gap, options_.braking_share * capacity, ctx.dt));
    // Never ask for more than this tick can deliver: a pair closing too fast (an obstacle that
    // appeared, a pair inside d_s) brakes as hard as the joints allow instead of making the level
    // infeasible. The last tick's command met its own bounds, so this one is reachable from it.
    const double bound = std::min(-approach + v_B, row_.dot(ctx.qdot) + kReachShare * capacity * ctx.dt);
    if (level.addRow(row_, bound, solver::kInf) < 0) break;
    row_pair_[static_cast<std::size_t>(rows_++)] = k;
  }
  return rows_;
}

}  // namespace capstack::tasks
