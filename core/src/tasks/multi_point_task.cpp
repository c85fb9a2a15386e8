#include "capstack/tasks/multi_point_task.hpp"

#include <cmath>
#include <set>
#include <stdexcept>

namespace capstack::tasks {

MultiPointTask::MultiPointTask(std::string name, const model::RobotModel& model, std::vector<Point> points)
    : Task(std::move(name)), points_(std::move(points)), targets_(points_.size(), Eigen::Vector3d::Zero()),
      velocities_(points_.size(), Eigen::Vector3d::Zero()), current_(points_.size(), Eigen::Vector3d::Zero()),
      has_target_(points_.size(), 0), J_(3, model.nq), row_(model.nq) {
  std::set<std::string> names;
  for (const Point& p : points_) {
    if (p.link < 0 || p.link >= static_cast<int>(model.links.size()))
      throw std::invalid_argument("task '" + this->name() + "': point '" + p.name + "' has no valid link");
    if (!names.insert(p.name).second) throw std::invalid_argument("task '" + this->name() + "': duplicate point '" + p.name + "'");
    if (!(p.weight >= 0.0) || !std::isfinite(p.weight) || !p.p_L.allFinite())
      throw std::invalid_argument("task '" + this->name() + "': point '" + p.name + "' needs a finite offset and weight >= 0");
  }
  gain_ = 10.0;
}

int MultiPointTask::findPoint(const std::string& point_name) const {
  for (std::size_t i = 0; i < points_.size(); ++i)
    if (points_[i].name == point_name) return static_cast<int>(i);
  return -1;
}

bool MultiPointTask::setTarget(int point, const Eigen::Vector3d& p_W, const Eigen::Vector3d& v_W) {
  if (point < 0 || point >= static_cast<int>(points_.size()) || !p_W.allFinite() || !v_W.allFinite()) return false;
  targets_[static_cast<std::size_t>(point)] = p_W;
  velocities_[static_cast<std::size_t>(point)] = v_W;
  has_target_[static_cast<std::size_t>(point)] = 1;
  return true;
}

void MultiPointTask::clearTarget(int point) {
  if (point >= 0 && point < static_cast<int>(points_.size())) has_target_[static_cast<std::size_t>(point)] = 0;
}

bool MultiPointTask::setWeight(int point, double w) {
  if (point < 0 || point >= static_cast<int>(points_.size()) || !std::isfinite(w) || w < 0.0) return false;
  points_[static_cast<std::size_t>(point)].weight = w;
  return true;
}

void MultiPointTask::prepare(TaskContext& ctx) {
  double sq = 0.0;
  for (std::size_t i = 0; i < points_.size(); ++i) {
    current_[i] = ctx.kin.X_WL[static_cast<std::size_t>(points_[i].link)] * points_[i].p_L;
    if (has_target_[i] != 0) sq += points_[i].weight * (targets_[i] - current_[i]).squaredNorm();
  }
  error_ = std::sqrt(sq);
}

int MultiPointTask::addRows(TaskContext& ctx, solver::Level& level) {
  int rows = 0;
  for (std::size_t i = 0; i < points_.size(); ++i) {
    if (has_target_[i] == 0 || points_[i].weight == 0.0) continue;
    kinematics::pointJacobianLinear(ctx.model, ctx.kin, points_[i].link, current_[i], J_);
    const double w = points_[i].weight;
    const Eigen::Vector3d rhs = w * (velocities_[i] + saturate(gain_ * (targets_[i] - current_[i]), max_speed_));
    for (int r = 0; r < 3; ++r) {
      row_ = w * J_.row(r);
      rows += level.addEquality(row_, rhs[r]) >= 0;
    }
  }
  return rows;
}

}  // namespace capstack::tasks
