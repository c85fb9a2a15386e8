#pragma once
// Private declarations of the hierarchical QP solver (capstack/solver/hqp.hpp is the public API).
// HqpSolver::Impl holds every workspace; its steps live in one source file each:
//
//   hqp_problem.cpp     Level / HqpProblem containers, toString(Status)
//   hqp_workspace.cpp   reserve(): sizing every buffer once (the solve never allocates)
//   hqp_intake.cpp      row intake: validating and loading the rows, gathering a level
//   hqp_rows.cpp        row products (batched) and rows reduced into the coordinates of Z
//   hqp_subproblem.cpp  the equality-constrained sub-problem (least squares) and its multipliers
//   hqp_active_set.cpp  the primal active-set search of one level (ratio test, leaving row)
//   hqp_warm_start.cpp  warm start: seeding, the speculative jump, deferral, remembering
//   hqp_freeze.cpp      after a level: freezing rows, the nullspace update of Z
//   hqp_results.cpp     the per-level results (residuals, active rows)
//   hqp_cascade.cpp     the cascade over the levels and the HqpSolver methods
//
// Notation (docs/solver.md): x ∈ Rⁿ the iterate; Z (n × free_dims) an orthonormal basis of the
// nullspace of the frozen rows, x = x_prev + Z q; a row's "reduced" form is Zᵀc. "Hard" rows are
// satisfied inequality rows of upper levels (constraints); "soft" rows are the rows of the level
// being solved (in the least-squares objective while active); the working set holds the hard rows
// currently held as equalities.

#include "capstack/solver/dense_qr.hpp"
#include "capstack/solver/hqp.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

namespace capstack::solver {

namespace detail {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

inline constexpr double kHuge = 1e100;  // row norms beyond are rejected; bounds beyond are ±inf
inline constexpr double kMaxDamping = 1e8;

enum class RowState : std::uint8_t { Pending, Soft, Hard, Frozen, Dropped };

// How a level's active-set run ended. Rejected: a speculative first jump was infeasible and
// nothing was changed (solveLevel with speculative = true).
enum class Outcome : std::uint8_t { Done, OutOfIterations, Rejected };

// Side of a row in a working set: the bound it is held at.
inline constexpr std::int8_t kInside = 0, kUpper = 1, kLower = -1;

// Signed distance of v from [l, u] (0 inside).
inline double violation(double v, double l, double u) {
  if (v > u) return v - u;
  if (v < l) return v - l;
  return 0.0;
}

// The first row to block a step (ratio test): x + step_length·step reaches its bound `side`.
struct BlockingRow {
  double step_length = 1.0;
  Index gid = -1;  // -1: nothing blocks, the full step is taken
  std::int8_t side = kInside;
};

}  // namespace detail

struct HqpSolver::Impl {
  using Index = Eigen::Index;
  using MatrixXd = Eigen::MatrixXd;
  using VectorXd = Eigen::VectorXd;
  using RowState = detail::RowState;
  using Outcome = detail::Outcome;

  // --- shape (reserve) -----------------------------------------------------------------------
  Index n = 0;                       // number of variables
  std::vector<Index> level_capacity;  // per level
  std::vector<Index> level_offset;    // per level: global id of its first row (+ the total)
  Index total_rows = 0;
  Index max_level_rows = 0;

  // --- per global row (valid for the current solve) ------------------------------------------
  std::vector<const double*> row_coef;  // the row's n coefficients (in the caller's Level)
  std::vector<double> lo, hi;           // bounds (hard rows: widened to include their value)
  std::vector<double> row_value;        // c·x at the current x (hard rows and the level's rows)
  std::vector<double> row_step;         // c·step of the current step (also scratch for values)
  std::vector<double> row_norm;         // ||c||
  std::vector<Index> unit_var;          // the variable of a unit row (addBound), else -1
  std::vector<RowState> row_state;
  std::vector<std::int8_t> side;        // soft rows: kInside/kUpper/kLower; hard rows: working-set side
  std::vector<char> in_working;         // hard row is in the working set
  // The value a working-set row is held at. A row that blocked is held where it blocked (within
  // rounding or the EXPAND relaxation of its bound, or slightly beyond it after drifting along
  // directions too small to block): pulling it onto the exact bound would move x off the
  // working-set manifold, break the monotone decrease and cycle at degenerate vertices. Only a
  // warm-started row is held at its bound, so the first step jumps there.
  std::vector<double> hold_value;

  // --- row lists -----------------------------------------------------------------------------
  std::vector<Index> hard;         // global ids of hard rows (changed only through the helpers
                                   // below, which keep the split lists for hardDots)
  std::vector<Index> hard_unit;    // the unit rows among them
  std::vector<const double*> hard_ptr;  // the general rows: coefficients and ids
  std::vector<Index> hard_gid;
  std::vector<Index> soft;         // global ids of the current level's rows
  std::vector<Index> frozen_new;   // rows frozen by the level just solved
  std::vector<Index> frozen_pos;   // their positions in the soft list
  std::vector<Index> working;      // working set (hard rows), ordered like the QR of working_qr
  std::vector<Index> id_scratch;   // scratch list of row ids (as large as `hard`)

  // --- warm start: per level (plus the tie-break level), the soft sides and working set ------
  std::vector<std::vector<std::int8_t>> warm_side;
  std::vector<std::vector<Index>> warm_working;
  std::vector<std::vector<std::int8_t>> warm_working_side;
  std::vector<Index> warm_rows;   // row count of each level at the last solve
  // Level ended with every row satisfied (nothing frozen) at the last solve: it may be deferred.
  std::vector<char> warm_feasible;
  std::vector<Index> deferred;     // rows of a deferred level (hard provisionally)

  // --- nullspace basis of the frozen rows ----------------------------------------------------
  MatrixXd Z, z_scratch;   // Z: n × free_dims, orthonormal columns
  Index free_dims = 0;     // columns of Z: directions no frozen row fixes
  bool z_identity = true;  // Z = I (nothing frozen yet; Z's storage is not filled)

  // --- iterates and sub-problem workspace ----------------------------------------------------
  VectorXd x;              // the iterate (feasible for the hard and frozen rows)
  VectorXd x_minimiser;    // x + step: the sub-problem's minimiser
  VectorXd step;           // in x coordinates: Z step_reduced
  VectorXd particular;     // head: s₁ with R₁₁ᵀ s₁ = hold − c·x (fixes the working rows)
  VectorXd step_reduced;   // the step in the coordinates of Z
  VectorXd grad_reduced;   // gradient of the level objective, Zᵀ grad (+ damping)
  VectorXd multiplier;     // Lagrange multipliers of the working set (in QR order)
  VectorXd scratch;
  VectorXd lsq_rhs;        // right-hand side of the least squares over the free directions
  VectorXd free_coords;    // its solution: coordinates in the working set's nullspace
  VectorXd x_reduced;      // Qᵀ Zᵀ x (damped levels)
  VectorXd soft_dots;      // active soft rows · particular step (explicit nullspace path)
  MatrixXd working_qr;     // QR of the reduced working-set normals Zᵀ C_Wᵀ (+ carried rows);
                           // scratch for the reduced frozen rows in freezeLevel
  MatrixXd basis;          // explicit nullspace bases (+ one column for the particular step)
  MatrixXd lsq_block;      // least-squares matrix over the free directions
  MatrixXd soft_reduced;   // reduced rows Zᵀc of the soft list (column j: soft[j])
  MatrixXd frozen_t;       // the reduced frozen rows transposed (the rank test on the transpose)
  // soft_reduced is filled on first use (ensureSoftReduced): a level whose working set fixes
  // every free direction and whose frozen rows are known to have full rank never needs it.
  bool soft_reduced_ready = false;
  VectorXd grad;                   // gradient of the level objective in x coordinates
  std::vector<char> unit_seen;     // per variable: a frozen unit row covers it (freezeLevel)
  VectorXd qr_tau, qr_norms;       // pivoted QR: reflector scalars, column norms
  Eigen::Matrix<Index, Eigen::Dynamic, 1> qr_perm;  // pivoted QR: column permutation
  // Batched row products (rowDots): the dense rows' pointers, their ids and the results.
  std::vector<const double*> dot_ptr;
  std::vector<Index> dot_gid;
  std::vector<double> dot_val;
  dense::LsqWorkspace lsq;
  Index working_rank = 0;  // rank of the current working set (its QR's leading block)
  double row_scale = 1.0;  // max(1, largest row norm): the scale of rank decisions

  HqpOptions opt;

  // hqp_workspace.cpp
  void reserve(const HqpProblem& shape);

  // hqp_intake.cpp
  bool loadRows(const HqpProblem& prob, HqpSolution& sol);
  void gatherLevel(const HqpProblem& prob, std::size_t k);

  // hqp_rows.cpp
  void rowDots(const std::vector<Index>& ids, const VectorXd& y, std::vector<double>& out);
  void scatterDots(const double* const* rows, const Index* gids, Index m, const VectorXd& y, std::vector<double>& out);
  void hardTruncate(std::size_t size);
  void hardDots(const VectorXd& y, std::vector<double>& out);
  void ensureSoftReduced();

  // hqp_subproblem.cpp
  void solveEqp(double mu, double lsq_tol);
  void solveFreeExplicit(Index nullity, double lsq_tol);
  void multipliers(double mu);

  // hqp_active_set.cpp
  Outcome solveLevel(std::size_t k, double mu, int& iters, bool speculative);
  detail::BlockingRow ratioTest(bool zero_step, double block_threshold, double expand, bool bland);
  Index leavingRow(bool bland);
  bool satisfiedAtX() const;

  // hqp_warm_start.cpp
  void resetWarm();
  double initSoftSides(std::size_t k, double mu);
  void seedWorkingSet(std::size_t k);
  bool acceptJump();
  void rememberWorkingSet(std::size_t k);
  bool deferrable(const HqpProblem& prob, std::size_t k) const;
  bool tryDeferredLevels(const HqpProblem& prob, std::size_t& k, int& iters, bool& ok, HqpSolution& sol);

  // hqp_freeze.cpp
  void freezeLevel();

  // hqp_results.cpp
  void fillResults(const HqpProblem& prob, HqpSolution& sol, bool tracked);

  // hqp_cascade.cpp
  Status solve(const HqpProblem& prob, HqpSolution& sol);

  // --- small helpers (inline: used in the loops over rows) -----------------------------------
  static double levelDamping(const HqpProblem& prob, std::size_t k) {
    const double mu = prob.levels[k].damping;
    return std::isfinite(mu) && mu > 0.0 ? std::min(mu, detail::kMaxDamping) : 0.0;
  }
  double feasTol(Index gid, double bound) const {
    return opt.feasibility_tolerance * std::max(1.0, row_norm[static_cast<std::size_t>(gid)]) *
           std::max(1.0, std::abs(bound));
  }
  // The bound a row is held at on side s (kUpper: hi, else lo).
  double bound(Index gid, std::int8_t s) const {
    return s == detail::kUpper ? hi[static_cast<std::size_t>(gid)] : lo[static_cast<std::size_t>(gid)];
  }
  // Outside [lo, hi] by more than the feasibility tolerance.
  bool infeasible(Index gid, double value) const {
    const auto ug = static_cast<std::size_t>(gid);
    return (value > hi[ug] && value - hi[ug] > feasTol(gid, hi[ug])) ||
           (value < lo[ug] && lo[ug] - value > feasTol(gid, lo[ug]));
  }
  void hardClear() {
    hard.clear();
    hard_unit.clear();
    hard_ptr.clear();
    hard_gid.clear();
  }
  void hardPush(Index gid) {
    hard.push_back(gid);
    const auto ug = static_cast<std::size_t>(gid);
    if (unit_var[ug] >= 0) {
      hard_unit.push_back(gid);
    } else {
      hard_ptr.push_back(row_coef[ug]);
      hard_gid.push_back(gid);
    }
  }
  // Row in the reduced coordinates of Z: out[0..free_dims) = Zᵀ c.
  void reduce(Index gid, double* out) const {
    const Index u = unit_var[static_cast<std::size_t>(gid)];
    if (z_identity) {
      if (u >= 0) {
        std::fill(out, out + n, 0.0);
        out[u] = 1.0;
      } else {
        std::memcpy(out, row_coef[static_cast<std::size_t>(gid)], static_cast<std::size_t>(n) * sizeof(double));
      }
    } else if (u >= 0) {
      // Zᵀ e_u is row u of Z.
      const double* zu = Z.data() + u;
      const Index ld = Z.outerStride();
      for (Index c = 0; c < free_dims; ++c) out[c] = zu[c * ld];
    } else {
      dense::multiplyTransposed(Z.leftCols(free_dims), row_coef[static_cast<std::size_t>(gid)], out);
    }
  }
  // Reduced soft row j (position in the soft list) into out: from soft_reduced when Z is not
  // the identity (reduced once per level), else copied directly.
  void reducedSoftRow(std::size_t j, double* out) {
    if (z_identity) {
      reduce(soft[j], out);
      return;
    }
    ensureSoftReduced();
    std::memcpy(out, soft_reduced.col(static_cast<Index>(j)).data(), static_cast<std::size_t>(free_dims) * sizeof(double));
  }
};

}  // namespace capstack::solver
