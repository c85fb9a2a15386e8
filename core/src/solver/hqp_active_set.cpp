// The primal active-set search of one level: sub-problem, ratio test, add the blocking row or at
// a sub-problem minimiser drop the row with the worst wrong-sign multiplier, with Bland's rule
// and an EXPAND relaxation against cycling at degenerate vertices.
#include "hqp_internal.hpp"

namespace capstack::solver {

using detail::BlockingRow;
using detail::kInside;
using detail::kLower;
using detail::kUpper;

// Primal active-set method for one level. OutOfIterations: the budget ran out (x is then the
// last feasible iterate). speculative: the hard rows need not hold at x; the warm working set
// and sides are tried in one jump that must land feasible (acceptJump), else Rejected.
HqpSolver::Impl::Outcome HqpSolver::Impl::solveLevel(std::size_t k, double mu, int& iters, bool speculative) {
  const double soft_scale = initSoftSides(k, mu);
  seedWorkingSet(k);
  const double lsq_tol = opt.rank_tolerance * std::max(soft_scale, row_scale);
  bool first = true;  // the first step from a warm working set
  bool ok = true;
  // x is the minimiser of the sub-problem of the current working set (skip to the multipliers).
  bool at_min = false;
  if (speculative) {
    if (free_dims == 0 || iters >= opt.max_iterations) return Outcome::Rejected;
    ++iters;
    solveEqp(mu, lsq_tol);
    if (!acceptJump()) {
      for (Index gid : working) in_working[static_cast<std::size_t>(gid)] = 0;
      working.clear();
      return Outcome::Rejected;
    }
    first = false;
    at_min = true;
  }
  int degenerate = 0;  // consecutive iterations without progress
  bool bland = false;
  // EXPAND (Gill, Murray, Saunders & Wright 1989): in a degenerate run the blocking bounds are
  // relaxed by a tolerance that grows with every step, so every step has positive length and
  // the method cannot cycle at a vertex with more active rows than free directions (many
  // collision rows touching at once). The relaxation stays below the feasibility tolerance.
  double expand = 0.0;
  while (true) {
    if (free_dims == 0) break;
    if (!at_min) {
      if (iters >= opt.max_iterations) {
        ok = false;
        break;
      }
      ++iters;
      solveEqp(mu, lsq_tol);
      // Ratio test along the step over inactive hard rows and inside soft rows.
      const double step_norm = step.norm();
      // A row blocks only if the step moves along it by more than rounding: with a relative
      // threshold a row that the QR would drop as dependent of the working set (a·p ≈ 0 up to
      // rounding) cannot be added again and again at step length 0. (A row whose direction is
      // below the rank threshold cannot block: the QR would drop it as dependent again.)
      const double block_threshold = std::max(2.0 * opt.rank_tolerance * row_scale, 1e-9) * step_norm;
      // With the working set fixing every free direction (rank == free_dims) the step only
      // corrects rounding; treating it as a move would add dependent rows at length 0 and cycle.
      const bool zero_step = step_norm <= 1e-11 * (1.0 + x.norm()) || (!first && working_rank == free_dims);
      hardDots(step, row_step);
      rowDots(soft, step, row_step);
      const BlockingRow block = ratioTest(zero_step, block_threshold, expand, bland);
      const double step_length = block.step_length;
      // Move.
      for (Index gid : hard) row_value[static_cast<std::size_t>(gid)] += step_length * row_step[static_cast<std::size_t>(gid)];
      for (Index gid : soft) row_value[static_cast<std::size_t>(gid)] += step_length * row_step[static_cast<std::size_t>(gid)];
      if (step_length >= 1.0) {
        x = x_minimiser;
      } else {
        x += step_length * step;
      }
      // No progress (a zero-length block, or a step that only corrects rounding) keeps the
      // count; only a real move resets it. After three, Bland's rule breaks the cycle.
      const bool moved = !zero_step && step_length > 0.0;
      degenerate = moved ? 0 : degenerate + 1;
      bland = bland || degenerate > 2;
      if (bland) expand = std::min(expand + 0.01 * opt.feasibility_tolerance, 0.5 * opt.feasibility_tolerance);
      if (block.gid >= 0) {
        const auto ub = static_cast<std::size_t>(block.gid);
        if (first) {
          // A warm working set need not be tight short of the minimiser: keep only the tight rows.
          std::size_t keep = 0;
          for (Index gid : working) {
            const auto ug = static_cast<std::size_t>(gid);
            const double b = bound(gid, side[ug]);
            if (std::abs(row_value[ug] - b) <= feasTol(gid, b)) {
              working[keep++] = gid;
            } else {
              in_working[ug] = 0;
            }
          }
          working.resize(keep);
        }
        if (row_state[ub] == RowState::Hard) {
          working.push_back(block.gid);
          in_working[ub] = 1;
          side[ub] = block.side;
          hold_value[ub] = row_value[ub];
        } else {
          side[ub] = block.side;  // a soft row enters the least squares at the bound it reached
        }
        first = false;
        continue;
      }
    }
    at_min = false;
    first = false;
    // At the sub-problem minimiser: optimal unless a multiplier has the wrong sign.
    multipliers(mu);
    const Index leaving = leavingRow(bland);
    if (leaving < 0) break;
    const auto ul = static_cast<std::size_t>(leaving);
    if (row_state[ul] == RowState::Hard) {
      in_working[ul] = 0;
      working.erase(std::find(working.begin(), working.end(), leaving));
    } else {
      // A soft row whose residual pulls it inside leaves the least squares.
      const double c = row_value[ul];
      side[ul] = c > hi[ul] ? kUpper : (c < lo[ul] ? kLower : kInside);
    }
  }
  rememberWorkingSet(k);
  for (Index gid : working) in_working[static_cast<std::size_t>(gid)] = 0;
  working.clear();
  return ok ? Outcome::Done : Outcome::OutOfIterations;
}

// The first row to block the step (row_step = c·step filled for the hard and soft rows), over
// inactive hard rows and inside soft rows. A row blocks only if c·step exceeds block_threshold
// (scaled by its norm); in a degenerate run (bland) the lowest row id wins among zero-length
// blocks and the bounds are relaxed by `expand`.
BlockingRow HqpSolver::Impl::ratioTest(bool zero_step, double block_threshold, double expand, bool bland) {
  BlockingRow block;
  if (zero_step) return block;
  auto test = [&](Index gid) {
    const auto ug = static_cast<std::size_t>(gid);
    const double along = row_step[ug];  // the row's change over the full step
    // Bland's rule in degenerate runs: among zero-length blocks take the lowest row id.
    auto take = [&](double length, std::int8_t sd) {
      if (length < block.step_length ||
          (bland && length <= 0.0 && block.step_length <= 0.0 && gid < block.gid)) {
        block.step_length = length;
        block.gid = gid;
        block.side = sd;
      }
    };
    const double row_threshold = block_threshold * std::max(1.0, row_norm[ug]);
    if (along > row_threshold && hi[ug] < kInf) {
      const double slack = expand * std::max(1.0, std::abs(hi[ug]));
      take(std::max(0.0, (hi[ug] + slack - row_value[ug]) / along), kUpper);
    } else if (along < -row_threshold && lo[ug] > -kInf) {
      const double slack = expand * std::max(1.0, std::abs(lo[ug]));
      take(std::max(0.0, (lo[ug] - slack - row_value[ug]) / along), kLower);
    }
  };
  for (Index gid : hard)
    if (!in_working[static_cast<std::size_t>(gid)]) test(gid);
  for (Index gid : soft)
    if (side[static_cast<std::size_t>(gid)] == kInside) test(gid);
  return block;
}

// At a sub-problem minimiser (multipliers computed): the row to leave the working set, or -1
// when x is optimal for the level. Candidates: working rows whose multiplier has the wrong sign
// (the objective decreases by releasing them), and active soft rows whose value lies on the
// inner side of their bound (their least-squares target pulls them into the feasible band).
// The worst one (scaled by the row norm) leaves; in a degenerate run (bland) the lowest id.
Eigen::Index HqpSolver::Impl::leavingRow(bool bland) {
  const double dual_tol = 1e-10 * std::max(1.0, grad_reduced.head(free_dims).lpNorm<Eigen::Infinity>());
  double worst = 0.0;
  Index worst_gid = -1;
  for (Index j = 0; j < working_rank; ++j) {
    const Index gid = working[static_cast<std::size_t>(j)];
    const auto sd = side[static_cast<std::size_t>(gid)];
    const double wrong_sign = multiplier[j] * (sd == kUpper ? 1.0 : -1.0);  // > 0 means wrong sign
    const double score = wrong_sign * row_norm[static_cast<std::size_t>(gid)];
    if (score > dual_tol && (bland ? (worst_gid < 0 || gid < worst_gid) : score > worst)) {
      worst = score;
      worst_gid = gid;
    }
  }
  for (Index gid : soft) {
    const auto ug = static_cast<std::size_t>(gid);
    const auto sd = side[ug];
    if (sd == kInside || lo[ug] == hi[ug]) continue;
    const double b = bound(gid, sd);
    const double inside_by = (row_value[ug] - b) * (sd == kUpper ? -1.0 : 1.0);  // > 0 means wrong sign
    const double score = inside_by * std::max(1.0, row_norm[ug]);
    if (inside_by > feasTol(gid, b) && (bland ? (worst_gid < 0 || gid < worst_gid) : score > worst)) {
      worst = score;
      worst_gid = gid;
    }
  }
  return worst_gid;
}

// Every row of the current level holds at x (within the feasibility tolerance).
bool HqpSolver::Impl::satisfiedAtX() const {
  for (Index gid : soft)
    if (infeasible(gid, row_value[static_cast<std::size_t>(gid)])) return false;
  return true;
}

}  // namespace capstack::solver
