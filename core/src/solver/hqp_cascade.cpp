// The cascade: levels solved in priority order (each by the active-set search in the nullspace
// of the rows frozen above it), the minimum-norm tie-break, and the public HqpSolver methods.
#include "hqp_internal.hpp"

namespace capstack::solver {

using detail::kInside;

Status HqpSolver::Impl::solve(const HqpProblem& prob, HqpSolution& sol) {
  const std::size_t L = prob.levels.size();
  bool shape_ok = prob.n_vars == n && L == level_capacity.size() && sol.levels.size() == L && sol.x.size() == n;
  for (std::size_t k = 0; shape_ok && k < L; ++k)
    shape_ok = prob.levels[k].numVars() == n && prob.levels[k].capacity() <= level_capacity[k];
  sol.iterations = 0;
  if (!shape_ok) {
    if (sol.x.size() == n) sol.x.setZero();
    sol.status = Status::InvalidInput;
    return sol.status;
  }
  const bool rejected = loadRows(prob, sol);
  // Warm start is per row index; a changed row count invalidates that level's memory.
  for (std::size_t k = 0; k < L; ++k) {
    if (warm_rows[k] != prob.levels[k].rows()) {
      std::fill(warm_side[k].begin(), warm_side[k].end(), kInside);
      warm_rows[k] = prob.levels[k].rows();
    }
  }
  hardClear();
  free_dims = n;
  z_identity = true;
  x.setZero();
  int iters = 0;
  bool ok = true;
  sol.levels_solved = 0;
  bool defer = opt.warm_start;
  std::size_t k = 0;
  while (k < L && ok) {
    gatherLevel(prob, k);
    hardDots(x, row_value);
    if (soft.empty()) {
      warm_feasible[k] = 1;
      sol.levels_solved = static_cast<int>(k) + 1;
      ++k;
      continue;
    }
    const double mu = levelDamping(prob, k);
    // An undamped level that x already satisfies is optimal (zero violation) as it is.
    if (mu == 0.0 && satisfiedAtX()) {
      freezeLevel();
      warm_feasible[k] = frozen_new.empty();
      sol.levels_solved = static_cast<int>(k) + 1;
      ++k;
      continue;
    }
    // Deferral (hqp_warm_start.cpp): if rejected, level k is solved normally and nothing more
    // is deferred in this solve.
    if (defer && k + 1 < L && deferrable(prob, k)) {
      if (tryDeferredLevels(prob, k, iters, ok, sol)) continue;
      defer = false;
    }
    ok = solveLevel(k, mu, iters, false) == Outcome::Done;
    if (ok) {
      freezeLevel();
      warm_feasible[k] = frozen_new.empty();
      sol.levels_solved = static_cast<int>(k) + 1;
    }
    ++k;
  }
  if (ok && free_dims > 0) {
    // Tie-break: minimum ||x|| over what the levels left free (an implicit level "x = 0" with
    // no rows: damping 1 on x).
    soft.clear();
    soft_reduced_ready = false;
    hardDots(x, row_value);
    ok = solveLevel(L, 1.0, iters, false) == Outcome::Done;
  }
  sol.iterations = iters;
  if (!x.allFinite()) {
    sol.x.setZero();
    sol.status = Status::NumericalFailure;
  } else {
    sol.x = x;
    sol.status = !ok ? Status::MaxIterations : (rejected ? Status::RowsRejected : Status::Solved);
  }
  fillResults(prob, sol, sol.status != Status::NumericalFailure);
  return sol.status;
}

HqpSolver::HqpSolver(HqpOptions options) : options_(options), impl_(std::make_unique<Impl>()) {}
HqpSolver::~HqpSolver() = default;
HqpSolver::HqpSolver(HqpSolver&&) noexcept = default;
HqpSolver& HqpSolver::operator=(HqpSolver&&) noexcept = default;

void HqpSolver::reserve(const HqpProblem& shape) {
  impl_->reserve(shape);
}

HqpSolution HqpSolver::makeSolution() const {
  HqpSolution sol;
  sol.x = Eigen::VectorXd::Zero(impl_->n);
  sol.levels.resize(impl_->level_capacity.size());
  for (std::size_t k = 0; k < impl_->level_capacity.size(); ++k) {
    sol.levels[k].active.reserve(static_cast<std::size_t>(impl_->level_capacity[k]));
    sol.levels[k].rejected_rows.reserve(static_cast<std::size_t>(impl_->level_capacity[k]));
  }
  return sol;
}

Status HqpSolver::solve(const HqpProblem& problem, HqpSolution& sol) noexcept {
  impl_->opt = options_;
  const Status st = impl_->solve(problem, sol);
  if (st != Status::MaxIterations || !options_.warm_start) return st;
  // A warm working set that leads the active-set method astray must not cost the tick its
  // result: retry once from scratch.
  const int warm_iterations = sol.iterations;
  impl_->resetWarm();
  const Status cold = impl_->solve(problem, sol);
  sol.iterations += warm_iterations;
  return cold;
}

void HqpSolver::resetWarmStart() noexcept {
  impl_->resetWarm();
}

}  // namespace capstack::solver
