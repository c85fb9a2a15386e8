#pragma once
// Velocity-damping collision avoidance (thesis eq. 3.21, 3.28–3.29) that respects braking, all
// pairs on one level. For every live pair of the collision matrix that this task covers and whose
// distance d is below its influence distance d_i, one row
//     nᵀ (J(p_A) − J(p_B)) q̇ ≥ −min(ε (d − d_s)/(d_i − d_s), v_brake(d − d_s)) + nᵀ v_B
// with n the unit normal from B to A, p_A, p_B the witness points, J(p) the linear point
// Jacobians (J(p_B) = 0 for an object) and v_B the object's known velocity (zero for robot
// capsules). ε is the approach speed allowed at d = d_i [m/s]; at d = d_s no approach is
// allowed, below d_s the bound is positive and pushes the pair apart. The thesis writes the bound
// with Δt (eq. 3.21) and folds Δt into ε; this form is the same with ε in m/s.
//
// v_brake is the approach speed from which the pair can still stop before d_s when the gap
// closes at a deceleration a: v Δt + v²/(2a) ≤ d − d_s. a is the share κ (braking_share) of what
// the joints' acceleration limits allow this pair this tick, a = κ Σᵢ |rowᵢ| a_max,ᵢ: the
// damper never asks for a stop that the acceleration-limited joints cannot make, whatever ε is.
// Nor does a row ask for more than one tick can deliver: its bound is capped at the row's value
// under the last command plus 0.9 of its one-tick reach Σᵢ |rowᵢ| a_max,ᵢ Δt, so a pair that is
// closing too fast or is inside d_s brakes (or separates) as hard as the joints allow, and the
// level stays feasible instead of being solved in least squares.
// The obstacle term nᵀ v_B is what keeps a static arm from being hit by a moving obstacle.

#include "capstack/tasks/task.hpp"

#include <vector>

namespace capstack::tasks {

class CollisionAvoidanceTask final : public Task {
 public:
  struct Options {
    bool self_pairs = true;            // robot capsule pairs
    bool object_pairs = true;          // robot capsule × external object pairs
    bool use_object_velocity = true;   // add nᵀ v_B for moving objects
    double braking_share = 0.5;        // κ in (0, 1]: the share of the pair's braking capacity counted on
  };
  CollisionAvoidanceTask(std::string name, const model::RobotModel& model,
                         const collision::CollisionMatrix& collisions, Options options);

  const char* kind() const override { return "collision"; }
  int maxRows() const override { return static_cast<int>(pairs_.size()); }
  // Evaluates (lazily) every covered live pair; error() is the smallest distance minus its d_s.
  void prepare(TaskContext& ctx) override;
  int addRows(TaskContext& ctx, solver::Level& level) override;

  const Options& options() const { return options_; }
  bool setOptions(const Options& o);  // false (nothing changed) unless 0 < braking_share ≤ 1
  // The pair behind row r of the last addRows() (r < rowCount()).
  int pairOfRow(int r) const { return row_pair_[static_cast<std::size_t>(r)]; }
  int rowCount() const { return rows_; }
  double minDistance() const { return min_distance_; }  // over covered, evaluated pairs [m]

 private:
  void selectPairs(const std::vector<collision::Pair>& all);
  bool covers(const collision::CollisionMatrix& m, int pair) const {
    return pair < m.selfPairCount() ? options_.self_pairs : options_.object_pairs;
  }

  Options options_;
  std::vector<int> pairs_;     // covered pairs
  std::vector<int> row_pair_;  // capacity = pairs_.size()
  int rows_ = 0;
  double min_distance_ = 0.0;
  Eigen::Matrix<double, 3, Eigen::Dynamic> Ja_, Jb_;
  Eigen::RowVectorXd row_;
  const std::vector<collision::Pair>* all_pairs_;
};

}  // namespace capstack::tasks
