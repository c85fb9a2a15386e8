// Row products: values c·y of many rows in one batched kernel call (unit rows read directly),
// the hard-row lists kept split for that, and the level's rows reduced into the coordinates of Z.
#include "hqp_internal.hpp"

namespace capstack::solver {

// out[gid] = c_gid·y for every row in ids: unit rows directly, the others in one batched
// kernel call.
void HqpSolver::Impl::rowDots(const std::vector<Index>& ids, const VectorXd& y, std::vector<double>& out) {
  Index m = 0;
  for (Index gid : ids) {
    const auto ug = static_cast<std::size_t>(gid);
    const Index u = unit_var[ug];
    if (u >= 0) {
      out[ug] = y[u];
      continue;
    }
    dot_ptr[static_cast<std::size_t>(m)] = row_coef[ug];
    dot_gid[static_cast<std::size_t>(m)] = gid;
    ++m;
  }
  scatterDots(dot_ptr.data(), dot_gid.data(), m, y, out);
}

// out[gids[i]] = rows[i]·y for m general rows, in one batched pass.
void HqpSolver::Impl::scatterDots(const double* const* rows, const Index* gids, Index m, const VectorXd& y,
                                  std::vector<double>& out) {
  dense::dotRows(rows, m, y.data(), n, dot_val.data());
  for (Index i = 0; i < m; ++i) out[static_cast<std::size_t>(gids[i])] = dot_val[static_cast<std::size_t>(i)];
}

// Keep the first `size` hard rows.
void HqpSolver::Impl::hardTruncate(std::size_t size) {
  std::swap(hard, id_scratch);  // id_scratch is free here (reserved to the same size: no allocation)
  hardClear();
  for (std::size_t i = 0; i < size; ++i) hardPush(id_scratch[i]);
}

// out[gid] = c_gid·y for every hard row (rowDots with the split kept up to date).
void HqpSolver::Impl::hardDots(const VectorXd& y, std::vector<double>& out) {
  for (Index gid : hard_unit) out[static_cast<std::size_t>(gid)] = y[unit_var[static_cast<std::size_t>(gid)]];
  scatterDots(hard_ptr.data(), hard_gid.data(), static_cast<Index>(hard_ptr.size()), y, out);
}

// Reduced rows of the current soft list in soft_reduced (once per level: Z is fixed within a
// level).
void HqpSolver::Impl::ensureSoftReduced() {
  if (soft_reduced_ready) return;
  for (std::size_t j = 0; j < soft.size(); ++j) reduce(soft[j], soft_reduced.col(static_cast<Index>(j)).data());
  soft_reduced_ready = true;
}

}  // namespace capstack::solver
