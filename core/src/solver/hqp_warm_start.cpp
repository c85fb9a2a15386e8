// Warm start: each level starts from the row sides and working set it ended with in the previous
// solve; the speculative jump of deferred levels; remembering the working set for the next solve.
// The solution does not depend on any of this (docs/solver.md), only the path does.
#include "hqp_internal.hpp"

namespace capstack::solver {

using detail::kInside;
using detail::kLower;
using detail::kUpper;

void HqpSolver::Impl::resetWarm() {
  for (auto& s : warm_side) std::fill(s.begin(), s.end(), kInside);
  for (auto& s : warm_working) s.clear();
  for (auto& s : warm_working_side) s.clear();
  std::fill(warm_rows.begin(), warm_rows.end(), -1);
  std::fill(warm_feasible.begin(), warm_feasible.end(), 0);
}

// Sides of the soft rows of level k: violated rows (and equalities) at the bound they violate,
// satisfied rows inside unless the warm start had them at a bound. Returns the scale of the
// level's least squares, max(1, μ, largest row norm).
double HqpSolver::Impl::initSoftSides(std::size_t k, double mu) {
  const bool warm = opt.warm_start;
  double soft_scale = std::max(1.0, mu);
  for (std::size_t j = 0; j < soft.size(); ++j) {
    const Index gid = soft[j];
    const auto ug = static_cast<std::size_t>(gid);
    soft_scale = std::max(soft_scale, row_norm[ug]);
    const double c = row_value[ug];
    std::int8_t sd = kInside;
    if (lo[ug] == hi[ug]) {
      sd = kUpper;
    } else if (c > hi[ug]) {
      sd = kUpper;
    } else if (c < lo[ug]) {
      sd = kLower;
    } else if (warm && k < warm_side.size() && j < warm_side[k].size()) {
      const auto ws = warm_side[k][j];
      if ((ws == kUpper && hi[ug] < kInf) || (ws == kLower && lo[ug] > -kInf)) sd = ws;
    }
    side[ug] = sd;
  }
  return soft_scale;
}

// Working set of level k: the warm rows that are still hard, at most free_dims of them (their
// independence is checked by the sub-problem's QR). Held at their bound, so the first step jumps
// there.
void HqpSolver::Impl::seedWorkingSet(std::size_t k) {
  working.clear();
  if (!opt.warm_start) return;
  for (std::size_t j = 0; j < warm_working[k].size() && static_cast<Index>(working.size()) < free_dims; ++j) {
    const Index gid = warm_working[k][j];
    const auto ug = static_cast<std::size_t>(gid);
    if (gid >= total_rows || row_state[ug] != RowState::Hard || in_working[ug]) continue;
    const auto sd = warm_working_side[k][j];
    if (std::abs(bound(gid, sd)) == kInf) continue;
    working.push_back(gid);
    side[ug] = sd;
    in_working[ug] = 1;
    hold_value[ug] = bound(gid, sd);
  }
}

// The speculative first jump: x + step (from solveEqp) is taken whole if it satisfies every
// hard row outside the working set and every inside level row (within the feasibility
// tolerance; the bounds of hard rows are widened over the rounding, as after a level).
// Otherwise nothing changes and false is returned.
bool HqpSolver::Impl::acceptJump() {
  hardDots(step, row_step);
  rowDots(soft, step, row_step);
  // row_step becomes the row values after the jump.
  for (Index gid : hard) {
    const auto ug = static_cast<std::size_t>(gid);
    const double c = row_value[ug] + row_step[ug];
    row_step[ug] = c;
    if (in_working[ug]) continue;
    if (infeasible(gid, c)) return false;
  }
  for (Index gid : soft) {
    const auto ug = static_cast<std::size_t>(gid);
    const double c = row_value[ug] + row_step[ug];
    row_step[ug] = c;
    if (side[ug] != kInside) continue;
    if (infeasible(gid, c)) return false;
  }
  for (Index gid : hard) {
    const auto ug = static_cast<std::size_t>(gid);
    row_value[ug] = row_step[ug];
    if (!in_working[ug]) {
      lo[ug] = std::min(lo[ug], row_value[ug]);
      hi[ug] = std::max(hi[ug], row_value[ug]);
    }
  }
  for (Index gid : soft) row_value[static_cast<std::size_t>(gid)] = row_step[static_cast<std::size_t>(gid)];
  x = x_minimiser;
  return true;
}

// Remember level k's row sides and working set for the next solve.
void HqpSolver::Impl::rememberWorkingSet(std::size_t k) {
  if (k >= warm_side.size()) return;
  for (std::size_t j = 0; j < soft.size() && j < warm_side[k].size(); ++j)
    warm_side[k][j] = side[static_cast<std::size_t>(soft[j])];
  warm_working[k].clear();
  warm_working_side[k].clear();
  for (Index gid : working) {
    if (warm_working[k].size() >= static_cast<std::size_t>(n)) break;
    warm_working[k].push_back(gid);
    warm_working_side[k].push_back(side[static_cast<std::size_t>(gid)]);
  }
}

// Level k (its rows gathered in the soft list) may be deferred: undamped inequalities only, and
// every row was satisfied at the end of the last solve.
bool HqpSolver::Impl::deferrable(const HqpProblem& prob, std::size_t k) const {
  if (!warm_feasible[k] || levelDamping(prob, k) != 0.0) return false;
  for (Index gid : soft)
    if (!(lo[static_cast<std::size_t>(gid)] < hi[static_cast<std::size_t>(gid)])) return false;
  return true;
}

// Deferral: levels of inequalities that ended satisfied last time need no solve of their own if
// the warm jump of the first level below them satisfies them too. Their rows are made hard at
// once; an accepted jump proves their optimal violation zero. Level k (gathered, deferrable) and
// the deferrable levels below it are tried. Returns true when the jump was taken (k then is the
// next level to solve, ok false if that level ran out of iterations); false when it was rejected:
// then everything is as before the call (level k gathered) and the caller solves k normally.
bool HqpSolver::Impl::tryDeferredLevels(const HqpProblem& prob, std::size_t& k, int& iters, bool& ok,
                                        HqpSolution& sol) {
  const std::size_t L = prob.levels.size();
  deferred.clear();
  const std::size_t hard_before = hard.size();
  const std::size_t level_k_rows = soft.size();
  std::size_t j = k;
  while (j + 1 < L && (j == k || deferrable(prob, j))) {
    for (Index gid : soft) {
      row_state[static_cast<std::size_t>(gid)] = RowState::Hard;
      hardPush(gid);
      deferred.push_back(gid);
    }
    gatherLevel(prob, ++j);
  }
  if (!soft.empty()) {
    const Outcome o = solveLevel(j, levelDamping(prob, j), iters, true);
    if (o != Outcome::Rejected) {
      ok = o == Outcome::Done;
      sol.levels_solved = static_cast<int>(j);
      if (ok) {
        freezeLevel();
        warm_feasible[j] = frozen_new.empty();
        sol.levels_solved = static_cast<int>(j) + 1;
      }
      k = j + 1;
      return true;
    }
  }
  // Rejected: undo (the rows of the levels below k back to pending, level k's back to soft).
  for (Index gid : soft) row_state[static_cast<std::size_t>(gid)] = RowState::Pending;
  hardTruncate(hard_before);
  for (std::size_t i = 0; i < deferred.size(); ++i)
    row_state[static_cast<std::size_t>(deferred[i])] = i < level_k_rows ? RowState::Soft : RowState::Pending;
  soft.assign(deferred.begin(), deferred.begin() + static_cast<std::ptrdiff_t>(level_k_rows));
  soft_reduced_ready = false;
  return false;
}

}  // namespace capstack::solver
