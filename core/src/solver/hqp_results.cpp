// The per-level results at the returned x: violation norms and the rows at or beyond a bound.
#include "hqp_internal.hpp"

namespace capstack::solver {

using detail::violation;

// tracked: row_value holds the value at sol.x of every hard row and of the rows of the level
// being solved (updated with every step), so only frozen rows and rows of levels not reached
// need a product. (Frozen rows keep their value only up to the rank threshold when they were
// dependent.)
void HqpSolver::Impl::fillResults(const HqpProblem& prob, HqpSolution& sol, bool tracked) {
  // Row values at x into row_step: unit rows directly, the others in one batched pass.
  std::vector<double>& value = row_step;
  Index m = 0;
  for (std::size_t k = 0; k < prob.levels.size(); ++k) {
    for (Index i = 0; i < prob.levels[k].rows(); ++i) {
      const auto gid = static_cast<std::size_t>(level_offset[k] + i);
      if (row_state[gid] == RowState::Dropped) continue;
      if (tracked && (row_state[gid] == RowState::Hard || row_state[gid] == RowState::Soft)) {
        value[gid] = row_value[gid];
        continue;
      }
      const Index u = unit_var[gid];
      if (u >= 0) {
        value[gid] = sol.x[u];
      } else {
        dot_ptr[static_cast<std::size_t>(m)] = row_coef[gid];
        dot_gid[static_cast<std::size_t>(m)] = static_cast<Index>(gid);
        ++m;
      }
    }
  }
  scatterDots(dot_ptr.data(), dot_gid.data(), m, sol.x, value);
  for (std::size_t k = 0; k < prob.levels.size(); ++k) {
    const Level& lv = prob.levels[k];
    auto& res = sol.levels[k];
    res.active.clear();
    double sum_squares = 0.0;
    for (Index i = 0; i < lv.rows(); ++i) {
      const auto gid = static_cast<std::size_t>(level_offset[k] + i);
      if (row_state[gid] == RowState::Dropped) continue;
      const double l = lv.lower(i), u = lv.upper(i);
      const double c = value[gid];
      const double viol = violation(c, l, u);
      sum_squares += viol * viol;
      if (l == u) {
        res.active.push_back({i, Side::Equal});
        continue;
      }
      const double tol = opt.feasibility_tolerance * std::max(1.0, row_norm[gid]) * std::max(1.0, std::abs(c));
      if (c >= u - tol) {
        res.active.push_back({i, Side::Upper});
      } else if (c <= l + tol) {
        res.active.push_back({i, Side::Lower});
      }
    }
    res.residual_norm = std::sqrt(sum_squares);
  }
}

}  // namespace capstack::solver
