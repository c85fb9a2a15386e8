// The equality-constrained sub-problem of one active-set iteration: from x, the minimiser of the
// level objective with the working set held as equalities (the frozen rows through Z), by a
// pivoted QR of the working set and a minimum-norm least squares over its nullspace; and the
// working set's Lagrange multipliers at that minimiser.
#include "hqp_internal.hpp"

namespace capstack::solver {

using detail::kInside;

// From x (feasible), the minimiser x_minimiser = x + step of the level objective with the
// working set held as equalities (and the frozen rows, through Z). Drops linearly dependent
// working rows.
void HqpSolver::Impl::solveEqp(double mu, double lsq_tol) {
  const Index r = free_dims;
  // working_qr: reduced normals of the working set, QR with pivoting to find dependent rows.
  // The level's active rows follow as carried columns (rotated by Qᵀ in the same pass) unless
  // the working set can fix every free direction (then they are not needed, see below).
  const auto n_working = static_cast<Index>(working.size());
  for (Index j = 0; j < n_working; ++j) reduce(working[static_cast<std::size_t>(j)], working_qr.col(j).data());
  // With few free directions left for many active rows (a task level under a large working
  // set), the explicit nullspace basis N of the working set is cheaper than rotating every
  // active row through the QR: the least-squares block A·N (the same matrix as the rotated
  // rows' tails) is then formed by batched row products.
  Index n_active = 0;
  for (Index gid : soft) n_active += side[static_cast<std::size_t>(gid)] != kInside;
  const bool explicit_null =
      opt.fast_paths && mu == 0.0 && n_working > 0 && n_working < r && 2 * (r - n_working) < n_active;
  Index n_carried = 0;
  if (n_working < r && !explicit_null) {
    for (std::size_t j = 0; j < soft.size(); ++j) {
      if (side[static_cast<std::size_t>(soft[j])] == kInside) continue;
      reducedSoftRow(j, working_qr.col(n_working + n_carried).data());
      ++n_carried;
    }
  }
  working_rank = n_working == 0 ? 0
                                : dense::qr(working_qr.topLeftCorner(r, n_working + n_carried), qr_tau.data(),
                                            qr_perm.data(), qr_norms.data(), opt.rank_tolerance * row_scale, true,
                                            n_carried);
  const Index rank = working_rank;
  if (n_working > 0) {
    // Reorder the working set like the QR columns and drop the dependent tail.
    id_scratch.assign(working.begin(), working.end());
    for (Index j = 0; j < n_working; ++j) {
      const Index gid = id_scratch[static_cast<std::size_t>(qr_perm[j])];
      if (j < rank) {
        working[static_cast<std::size_t>(j)] = gid;
      } else {
        in_working[static_cast<std::size_t>(gid)] = 0;
      }
    }
    working.resize(static_cast<std::size_t>(rank));
  }
  // Particular step: with G P = Q R (G the reduced working normals), the step is q = Q [s1; v]
  // where R11ᵀ s1 = (hold − c·x) fixes the working rows and v ∈ R^nullity (nullity = r − rank)
  // ranges over their nullspace. Least-squares rows are rotated by Qᵀ instead of forming the
  // nullspace basis.
  for (Index j = 0; j < rank; ++j) {
    const Index gid = working[static_cast<std::size_t>(j)];
    particular[j] = hold_value[static_cast<std::size_t>(gid)] - row_value[static_cast<std::size_t>(gid)];
  }
  auto qr_block = working_qr.topLeftCorner(r, std::max<Index>(n_working, 0));
  if (rank > 0) dense::solveUpperTransposed(qr_block, rank, particular.head(rank));
  const Index nullity = r - rank;
  if (explicit_null && nullity > 0) {
    solveFreeExplicit(nullity, lsq_tol);
    return;
  }
  // Least squares over the free directions: active soft rows, then damping rows (none when
  // the working set fixes every direction: the rows need not be rotated then).
  Index lsq_rows = 0;
  Index carried = 0;
  for (std::size_t j = 0; nullity > 0 && j < soft.size(); ++j) {
    const Index gid = soft[j];
    const auto sg = side[static_cast<std::size_t>(gid)];
    if (sg == kInside) continue;
    auto rotated = scratch.head(r);  // Qᵀ Zᵀ c of this row
    if (carried < n_carried) {
      rotated = working_qr.col(n_working + carried).head(r);
      ++carried;
    } else {
      // The working set was dependent (rank < r ≤ n_working): rotate here.
      reducedSoftRow(j, rotated.data());
      if (rank > 0) dense::applyQt(qr_block, qr_tau.data(), rank, rotated);
    }
    lsq_block.row(lsq_rows).head(nullity) = rotated.segment(rank, nullity).transpose();
    lsq_rhs[lsq_rows] = bound(gid, sg) - row_value[static_cast<std::size_t>(gid)] -
                        rotated.head(rank).dot(particular.head(rank));
    ++lsq_rows;
  }
  if (mu > 0.0 && nullity > 0) {
    // μ²||x + Z q||² = μ²||Qᵀ Zᵀx + [s1; v]||² + const.
    if (z_identity) {
      x_reduced.head(r) = x;
    } else {
      x_reduced.head(r).noalias() = Z.leftCols(r).transpose().lazyProduct(x);
    }
    if (rank > 0) dense::applyQt(qr_block, qr_tau.data(), rank, x_reduced.head(r));
    lsq_block.block(lsq_rows, 0, nullity, nullity).setIdentity();
    lsq_block.block(lsq_rows, 0, nullity, nullity) *= mu;
    lsq_rhs.segment(lsq_rows, nullity) = -mu * x_reduced.segment(rank, nullity);
    lsq_rows += nullity;
  }
  free_coords.head(nullity).setZero();
  if (nullity > 0 && lsq_rows > 0)
    dense::minNormLeastSquares(lsq_block.topLeftCorner(lsq_rows, nullity), lsq_rhs.head(lsq_rows), lsq_tol, lsq,
                               free_coords.head(nullity));
  step_reduced.head(rank) = particular.head(rank);
  step_reduced.segment(rank, nullity) = free_coords.head(nullity);
  if (rank > 0) dense::applyQ(qr_block, qr_tau.data(), rank, step_reduced.head(r));
  if (z_identity) {
    step = step_reduced;
  } else {
    dense::multiply(Z.leftCols(r), step_reduced.data(), step.data());
  }
  x_minimiser = x + step;
}

// The free part of solveEqp through an explicit basis (undamped; `working_rank` working rows
// factored in working_qr, `particular` holds s1): N = Q[:, rank..r) spans the working set's
// nullspace in reduced coordinates, the particular step is q0 = Q [s1; 0], and v minimises
// ||A N v − (b − c·x − A q0)|| over the active soft rows A (reduced). Then q = q0 + N v.
// Mathematically the same least-squares problem as with the rotated rows (Qᵀaᵀ = [a·Q1; Nᵀaᵀ]).
void HqpSolver::Impl::solveFreeExplicit(Index nullity, double lsq_tol) {
  const Index r = free_dims;
  const Index rank = working_rank;
  auto qr_block = working_qr.topLeftCorner(r, rank);
  // N and q0 in one pass over the reflectors: column `nullity` of the block is [s1; 0].
  auto basis_and_q0 = basis.topLeftCorner(r, nullity + 1);
  basis_and_q0.setZero();
  for (Index c = 0; c < nullity; ++c) basis_and_q0(rank + c, c) = 1.0;
  basis_and_q0.col(nullity).head(rank) = particular.head(rank);
  dense::applyQColumns(qr_block, qr_tau.data(), rank, basis_and_q0);
  auto N = basis.topLeftCorner(r, nullity);
  step_reduced.head(r) = basis_and_q0.col(nullity);
  Index lsq_rows = 0;
  for (std::size_t j = 0; j < soft.size(); ++j) {
    const Index gid = soft[j];
    if (side[static_cast<std::size_t>(gid)] == kInside) continue;
    if (z_identity) {
      dot_ptr[static_cast<std::size_t>(lsq_rows)] = row_coef[static_cast<std::size_t>(gid)];
    } else {
      ensureSoftReduced();
      dot_ptr[static_cast<std::size_t>(lsq_rows)] = soft_reduced.col(static_cast<Index>(j)).data();
    }
    dot_gid[static_cast<std::size_t>(lsq_rows)] = gid;
    ++lsq_rows;
  }
  for (Index c = 0; c < nullity; ++c)
    dense::dotRows(dot_ptr.data(), lsq_rows, N.col(c).data(), r, lsq_block.col(c).data());
  dense::dotRows(dot_ptr.data(), lsq_rows, step_reduced.data(), r, soft_dots.data());
  for (Index i = 0; i < lsq_rows; ++i) {
    const Index gid = dot_gid[static_cast<std::size_t>(i)];
    const auto ug = static_cast<std::size_t>(gid);
    lsq_rhs[i] = bound(gid, side[ug]) - row_value[ug] - soft_dots[i];
  }
  free_coords.head(nullity).setZero();
  if (lsq_rows > 0)
    dense::minNormLeastSquares(lsq_block.topLeftCorner(lsq_rows, nullity), lsq_rhs.head(lsq_rows), lsq_tol, lsq,
                               free_coords.head(nullity));
  dense::multiply(N, free_coords.data(), scratch.data());
  step_reduced.head(r) += scratch.head(r);
  if (z_identity) {
    step = step_reduced;
  } else {
    dense::multiply(Z.leftCols(r), step_reduced.data(), step.data());
  }
  x_minimiser = x + step;
}

// Lagrange multipliers of the working set at x (the sub-problem minimiser): R λ = Qᵀ ∇f
// (reduced), in the working set's QR order. Written into `multiplier` (nothing when the working
// set is empty).
void HqpSolver::Impl::multipliers(double mu) {
  const Index r = free_dims;
  // ∇ of ½||w||² over the active rows: Σ residual · row in x coordinates (unit rows scattered,
  // the others in one batched pass), then reduced by Zᵀ. This needs no reduced rows.
  Index m = 0;
  for (Index gid : soft) {
    const auto ug = static_cast<std::size_t>(gid);
    const auto sg = side[ug];
    if (sg == kInside || unit_var[ug] >= 0) continue;
    dot_ptr[static_cast<std::size_t>(m)] = row_coef[ug];
    dot_val[static_cast<std::size_t>(m)] = row_value[ug] - bound(gid, sg);
    ++m;
  }
  dense::combineRows(dot_ptr.data(), dot_val.data(), m, n, grad.data());
  for (Index gid : soft) {
    const auto ug = static_cast<std::size_t>(gid);
    const auto sg = side[ug];
    if (sg == kInside || unit_var[ug] < 0) continue;
    grad[unit_var[ug]] += row_value[ug] - bound(gid, sg);
  }
  if (z_identity) {
    grad_reduced.head(r) = grad;
  } else {
    dense::multiplyTransposed(Z.leftCols(r), grad.data(), grad_reduced.data());
  }
  if (mu > 0.0) {
    if (z_identity) {
      grad_reduced.head(r) += mu * mu * x;
    } else {
      grad_reduced.head(r).noalias() += (mu * mu) * Z.leftCols(r).transpose().lazyProduct(x);
    }
  }
  if (working_rank == 0) return;
  auto qr_block = working_qr.topLeftCorner(r, working_rank);
  multiplier.head(r) = grad_reduced.head(r);
  dense::applyQt(qr_block, qr_tau.data(), working_rank, multiplier.head(r));
  dense::solveUpper(qr_block, working_rank, multiplier.head(r));
}

}  // namespace capstack::solver
