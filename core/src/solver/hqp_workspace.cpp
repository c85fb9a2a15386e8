// Sizing every workspace of the solver once, for problems shaped like the given one: after
// reserve() a solve neither allocates nor resizes.
#include "hqp_internal.hpp"

namespace capstack::solver {

using detail::kInside;

void HqpSolver::Impl::reserve(const HqpProblem& shape) {
  n = shape.n_vars;
  const std::size_t L = shape.levels.size();
  level_capacity.assign(L, 0);
  level_offset.assign(L + 1, 0);
  max_level_rows = 0;
  for (std::size_t k = 0; k < L; ++k) {
    level_capacity[k] = shape.levels[k].capacity();
    level_offset[k + 1] = level_offset[k] + level_capacity[k];
    max_level_rows = std::max(max_level_rows, level_capacity[k]);
  }
  total_rows = level_offset[L];
  const auto T = static_cast<std::size_t>(total_rows);
  row_coef.assign(T, nullptr);
  lo.assign(T, 0.0);
  hi.assign(T, 0.0);
  row_value.assign(T, 0.0);
  row_step.assign(T, 0.0);
  row_norm.assign(T, 0.0);
  unit_var.assign(T, -1);
  row_state.assign(T, RowState::Pending);
  side.assign(T, kInside);
  in_working.assign(T, 0);
  hold_value.assign(T, 0.0);
  hard.clear();
  hard.reserve(T);
  hard_unit.clear();
  hard_unit.reserve(T);
  hard_ptr.clear();
  hard_ptr.reserve(T);
  hard_gid.clear();
  hard_gid.reserve(T);
  soft.clear();
  soft.reserve(static_cast<std::size_t>(max_level_rows));
  frozen_new.clear();
  frozen_new.reserve(static_cast<std::size_t>(max_level_rows));
  frozen_pos.clear();
  frozen_pos.reserve(static_cast<std::size_t>(max_level_rows));
  working.clear();
  working.reserve(T);
  id_scratch.clear();
  id_scratch.reserve(T);
  dot_ptr.assign(T, nullptr);
  dot_gid.assign(T, 0);
  dot_val.assign(T, 0.0);
  warm_side.assign(L + 1, {});
  warm_working.assign(L + 1, {});
  warm_working_side.assign(L + 1, {});
  for (std::size_t k = 0; k <= L; ++k) {
    warm_side[k].assign(k < L ? static_cast<std::size_t>(level_capacity[k]) : 0, kInside);
    warm_working[k].reserve(static_cast<std::size_t>(n));
    warm_working_side[k].reserve(static_cast<std::size_t>(n));
  }
  warm_rows.assign(L + 1, -1);
  warm_feasible.assign(L + 1, 0);
  deferred.clear();
  deferred.reserve(T);

  Z.resize(n, n);
  z_scratch.resize(n, n);
  x.resize(n);
  x_minimiser.resize(n);
  step.resize(n);
  particular.resize(n);
  step_reduced.resize(n);
  grad_reduced.resize(n);
  multiplier.resize(n);
  scratch.resize(n);
  x_reduced.resize(n);
  free_coords.resize(n);
  lsq_rhs.resize(max_level_rows + n);
  soft_dots.resize(std::max<Index>(max_level_rows, 1));
  working_qr.resize(n, std::max<Index>(total_rows, n));
  basis.resize(n, n + 1);  // + 1: solveFreeExplicit carries its particular step as an extra column
  lsq_block.resize(max_level_rows + n, n);
  soft_reduced.resize(n, std::max<Index>(max_level_rows, 1));
  grad.resize(n);
  unit_seen.assign(static_cast<std::size_t>(n), 0);
  frozen_t.resize(std::max<Index>(max_level_rows, 1), n);
  qr_tau.resize(std::max<Index>(total_rows, n));
  qr_norms.resize(2 * std::max<Index>(total_rows, n));
  qr_perm.resize(std::max<Index>(total_rows, n));
  lsq.resize(max_level_rows + n, n);
}

}  // namespace capstack::solver
