// After a level: its equality rows and violated rows are frozen at their values (Z ← Z·null(F Z),
// the nullspace update), its satisfied inequality rows become hard rows for the levels below.
#include "hqp_internal.hpp"

namespace capstack::solver {

using detail::violation;

void HqpSolver::Impl::freezeLevel() {
  frozen_new.clear();
  frozen_pos.clear();
  double frozen_scale = 1.0;  // max(1, largest frozen row norm)
  for (std::size_t j = 0; j < soft.size(); ++j) {
    const Index gid = soft[j];
    const auto ug = static_cast<std::size_t>(gid);
    const double c = row_value[ug];
    const double viol = violation(c, lo[ug], hi[ug]);
    if (lo[ug] == hi[ug] || std::abs(viol) > feasTol(gid, viol > 0 ? hi[ug] : lo[ug])) {
      row_state[ug] = RowState::Frozen;
      frozen_new.push_back(gid);
      frozen_pos.push_back(static_cast<Index>(j));
      frozen_scale = std::max(frozen_scale, row_norm[ug]);
    } else {
      row_state[ug] = RowState::Hard;
      // Widen the bounds over the rounding, so the row is feasible at x.
      lo[ug] = std::min(lo[ug], c);
      hi[ug] = std::max(hi[ug], c);
      hardPush(gid);
    }
  }
  if (frozen_new.empty() || free_dims == 0) {
    soft_reduced_ready = false;
    return;
  }
  const Index r = free_dims;
  const auto n_frozen = static_cast<Index>(frozen_new.size());
  if (opt.fast_paths && n_frozen >= n) {
    // Unit rows for every variable among the frozen rows (a posture level at the bottom of the
    // stack): their span is all of R^n, so the reduced frozen rows contain Zᵀ, whose rows are
    // orthonormal: full rank r, every direction frozen (the rank test below would say the same,
    // its threshold is far below 1). No factorisation needed.
    Index covered = 0;
    for (Index gid : frozen_new) {
      const Index u = unit_var[static_cast<std::size_t>(gid)];
      if (u >= 0 && !unit_seen[static_cast<std::size_t>(u)]) {
        unit_seen[static_cast<std::size_t>(u)] = 1;
        ++covered;
      }
    }
    for (Index gid : frozen_new) {
      const Index u = unit_var[static_cast<std::size_t>(gid)];
      if (u >= 0) unit_seen[static_cast<std::size_t>(u)] = 0;
    }
    if (covered == n) {
      soft_reduced_ready = false;
      free_dims = 0;
      z_identity = false;
      return;
    }
  }
  // working_qr is free here; use it for the reduced frozen rows (r × n_frozen), taken from
  // soft_reduced when the level's solve left them there.
  for (Index j = 0; j < n_frozen; ++j) {
    if (soft_reduced_ready) {
      std::memcpy(working_qr.col(j).data(), soft_reduced.col(frozen_pos[static_cast<std::size_t>(j)]).data(),
                  static_cast<std::size_t>(r) * sizeof(double));
    } else {
      reduce(frozen_new[static_cast<std::size_t>(j)], working_qr.col(j).data());
    }
  }
  soft_reduced_ready = false;
  const double frozen_rank_tol = opt.rank_tolerance * std::max(frozen_scale, row_scale);
  if (n_frozen >= r) {
    // At least as many frozen rows as free directions: first the cheaper rank test on the
    // transpose (r reflectors over n_frozen-long columns instead of r over n_frozen columns);
    // full rank freezes every direction and no nullspace basis is needed.
    auto transposed = frozen_t.topLeftCorner(n_frozen, r);
    transposed = working_qr.topLeftCorner(r, n_frozen).transpose();
    if (dense::qr(transposed, qr_tau.data(), qr_perm.data(), qr_norms.data(), frozen_rank_tol, true) == r) {
      free_dims = 0;
      z_identity = false;
      return;
    }
  }
  auto frozen_block = working_qr.topLeftCorner(r, n_frozen);
  const Index frozen_rank = dense::qr(frozen_block, qr_tau.data(), qr_perm.data(), qr_norms.data(), frozen_rank_tol, true);
  if (frozen_rank == 0) return;
  const Index nullity = r - frozen_rank;  // free directions left
  if (nullity == 0) {
    free_dims = 0;
    z_identity = false;
    return;
  }
  // The nullspace of the reduced frozen rows: the last `nullity` columns of Q.
  // Built in place in Z when Z was the identity (r = n then).
  auto null_basis = z_identity ? Z.topLeftCorner(r, nullity) : basis.topLeftCorner(r, nullity);
  null_basis.setZero();
  for (Index c = 0; c < nullity; ++c) null_basis(frozen_rank + c, c) = 1.0;
  dense::applyQColumns(frozen_block, qr_tau.data(), frozen_rank, null_basis);
  if (z_identity) {
    z_identity = false;
  } else {
    // Z ← Z · null_basis.
    for (Index c = 0; c < nullity; ++c) dense::multiply(Z.leftCols(r), basis.col(c).data(), z_scratch.col(c).data());
    Z.leftCols(nullity) = z_scratch.leftCols(nullity);
  }
  free_dims = nullity;
}

}  // namespace capstack::solver
