// Row intake: every row of the problem is validated and loaded once per solve (bounds, norms,
// a pointer to its coefficients), and each level's rows are gathered when its turn comes.
#include "hqp_internal.hpp"

namespace capstack::solver {

using detail::kHuge;

// Returns whether any row was rejected as invalid (listed in sol.levels[k].rejected_rows).
bool HqpSolver::Impl::loadRows(const HqpProblem& prob, HqpSolution& sol) {
  bool rejected = false;
  row_scale = 1.0;
  // Squared norms of the general rows in one batched pass (unit rows have norm 1).
  Index m = 0;
  for (std::size_t k = 0; k < prob.levels.size(); ++k) {
    const Level& lv = prob.levels[k];
    for (Index i = 0; i < lv.rows() && i < level_capacity[k]; ++i)
      if (lv.unitIndex(i) < 0) dot_ptr[static_cast<std::size_t>(m++)] = lv.row(i).data();
  }
  dense::squaredNorms(dot_ptr.data(), m, n, dot_val.data());
  m = 0;
  for (std::size_t k = 0; k < prob.levels.size(); ++k) {
    const Level& lv = prob.levels[k];
    auto& rej = sol.levels[k].rejected_rows;
    rej.clear();
    const Index rows = std::min(lv.rows(), level_capacity[k]);
    const auto base = static_cast<std::size_t>(level_offset[k]);
    for (Index i = 0; i < rows; ++i) {
      const auto gid = base + static_cast<std::size_t>(i);
      const Index ui = lv.unitIndex(i);
      row_coef[gid] = lv.row(i).data();
      unit_var[gid] = ui;
      double l = lv.lower(i), u = lv.upper(i);
      // NaN or +inf for non-finite coefficients.
      const double norm2 = ui >= 0 ? 1.0 : dot_val[static_cast<std::size_t>(m++)];
      // Valid: a finite norm below 1e100, no NaN bound, l ≤ u, l below +1e100 and u above
      // −1e100 (finite bounds beyond count as infinite, which would make the row impossible).
      if (!(norm2 < kHuge * kHuge && l <= u && l < kHuge && u > -kHuge)) {
        row_state[gid] = RowState::Dropped;
        rej.push_back(i);
        rejected = true;
        continue;
      }
      if (l <= -kHuge) l = -kInf;
      if (u >= kHuge) u = kInf;
      if (l == -kInf && u == kInf) {  // a free row constrains nothing
        row_state[gid] = RowState::Dropped;
        continue;
      }
      lo[gid] = l;
      hi[gid] = u;
      const double norm = ui >= 0 ? 1.0 : std::sqrt(norm2);
      row_norm[gid] = norm;
      row_scale = std::max(row_scale, norm);
      row_state[gid] = RowState::Pending;
    }
    for (Index i = rows; i < level_capacity[k]; ++i) row_state[base + static_cast<std::size_t>(i)] = RowState::Dropped;
  }
  return rejected;
}

// Level k's pending rows become the soft list, with their values at x.
void HqpSolver::Impl::gatherLevel(const HqpProblem& prob, std::size_t k) {
  soft.clear();
  soft_reduced_ready = false;
  for (Index i = 0; i < prob.levels[k].rows(); ++i) {
    const Index gid = level_offset[k] + i;
    const auto ug = static_cast<std::size_t>(gid);
    if (row_state[ug] != RowState::Pending) continue;
    row_state[ug] = RowState::Soft;
    soft.push_back(gid);
  }
  // Every row is 0 at x = 0 (the levels before the first move).
  if (x.isZero(0.0)) {
    for (Index gid : soft) row_value[static_cast<std::size_t>(gid)] = 0.0;
  } else {
    rowDots(soft, x, row_value);
  }
}

}  // namespace capstack::solver
