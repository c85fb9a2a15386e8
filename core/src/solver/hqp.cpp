#include "capstack/solver/hqp.hpp"

#include "capstack/solver/dense_qr.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace capstack::solver {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

const char* toString(Status s) noexcept {
  switch (s) {
    case Status::Solved: return "Solved";
    case Status::RowsRejected: return "RowsRejected";
    case Status::MaxIterations: return "MaxIterations";
    case Status::InvalidInput: return "InvalidInput";
    case Status::NumericalFailure: return "NumericalFailure";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------
// Level / HqpProblem

Level::Level(Index n_vars, Index capacity)
    : At_(MatrixXd::Zero(n_vars, capacity)),
      l_(VectorXd::Zero(capacity)),
      u_(VectorXd::Zero(capacity)),
      unit_(static_cast<std::size_t>(capacity), -1) {}

Index Level::addRow(const Eigen::Ref<const Eigen::RowVectorXd>& a, double lower, double upper) noexcept {
  if (rows_ >= capacity() || a.size() != numVars()) return -1;
  At_.col(rows_) = a.transpose();
  l_[rows_] = lower;
  u_[rows_] = upper;
  unit_[static_cast<std::size_t>(rows_)] = -1;
  return rows_++;
}

Index Level::addBound(Index var, double lower, double upper) noexcept {
  if (rows_ >= capacity() || var < 0 || var >= numVars()) return -1;
  At_.col(rows_).setZero();
  At_(var, rows_) = 1.0;
  l_[rows_] = lower;
  u_[rows_] = upper;
  unit_[static_cast<std::size_t>(rows_)] = var;
  return rows_++;
}

HqpProblem::HqpProblem(Index n, std::span<const Index> capacity_per_level) : n_vars(n) {
  levels.reserve(capacity_per_level.size());
  for (Index c : capacity_per_level) levels.emplace_back(n, c);
}

// ---------------------------------------------------------------------------------------------
// Solver

namespace {

constexpr double kHuge = 1e100;  // row norms beyond are rejected; bounds beyond are ±inf
constexpr double kMaxDamping = 1e8;

enum class RowState : std::uint8_t { Pending, Soft, Hard, Frozen, Dropped };

// How a level's active-set run ended. Rejected: a speculative first jump was infeasible and
// nothing was changed (solveLevel with speculative = true).
enum class Outcome : std::uint8_t { Done, OutOfIterations, Rejected };


// Side of a row in a working set: the bound it is held at.
constexpr std::int8_t kInside = 0, kUpper = 1, kLower = -1;

inline double violation(double v, double l, double u) {
  if (v > u) return v - u;
  if (v < l) return v - l;
  return 0.0;
}

}  // namespace

struct HqpSolver::Impl {
  // Shape.
  Index n = 0;
  std::vector<Index> cap, offset;  // per level capacity and first global row id
  Index total = 0;
  Index max_level_rows = 0;

  // Per global row (valid for the current solve).
  std::vector<const double*> coef;
  std::vector<double> lo, hi, cx, cp, rnorm;
  std::vector<Index> unit;
  std::vector<RowState> state;
  std::vector<std::int8_t> side;   // soft rows: kInside/kUpper/kLower; hard rows: working-set side
  std::vector<char> in_w;          // hard row is in the working set
  // The value a working-set row is held at. A row that blocked is held where it blocked (within
  // rounding or the EXPAND relaxation of its bound, or slightly beyond it after drifting along
  // directions too small to block): pulling it onto the exact bound would move x off the
  // working-set manifold, break the monotone decrease and cycle at degenerate vertices. Only a
  // warm-started row is held at its bound, so the first step jumps there.
  std::vector<double> hold;

  std::vector<Index> hard;         // global ids of hard rows (changed only through the helpers
                                   // below, which keep the split lists for hardDots)
  std::vector<Index> hard_unit;    // the unit rows among them
  std::vector<const double*> hard_ptr;  // the general rows: coefficients and ids
  std::vector<Index> hard_gid;
  std::vector<Index> soft;         // global ids of the current level's rows
  std::vector<Index> frozen_new;   // rows frozen by the level just solved
  std::vector<Index> frozen_pos;   // their positions in the soft list
  std::vector<Index> w;            // working set (hard rows), ordered like the QR of G

  // Warm start: per level (plus the tie-break level), the soft sides and working set.
  std::vector<std::vector<std::int8_t>> warm_side;
  std::vector<std::vector<Index>> warm_w;
  std::vector<std::vector<std::int8_t>> warm_w_side;
  std::vector<Index> warm_rows;   // row count of each level at the last solve
  // Level ended with every row satisfied (nothing frozen) at the last solve: it may be deferred.
  std::vector<char> warm_feasible;
  std::vector<Index> deferred;     // rows of a deferred level (hard provisionally)

  // Nullspace basis of frozen rows.
  MatrixXd Z, Ztmp;
  Index r = 0;
  bool z_identity = true;

  // Iterates and EQP workspace.
  VectorXd x, xhat, p, qp, q, g, tmp, rhs_b, v, zx, soft_res;
  MatrixXd G, Y, B, Mhat, Ft;
  // Mhat holds the reduced rows of the current soft list (same Z). Filled on first use
  // (ensureMhat): a level whose working set fixes every free direction and whose frozen rows
  // are known to have full rank never needs them.
  bool mhat_ready = false;
  VectorXd gfull;                  // gradient of the level objective in x coordinates
  std::vector<char> unit_seen;     // per variable: a frozen unit row covers it (freezeLevel)
  VectorXd tauG, normsG;
  Eigen::Matrix<Index, Eigen::Dynamic, 1> permG;
  std::vector<Index> w_tmp;
  // Batched row products (rowDots): the dense rows' pointers, their ids and the results.
  std::vector<const double*> dot_ptr;
  std::vector<Index> dot_gid;
  std::vector<double> dot_val;
  dense::LsqWorkspace lsq;
  Index rho = 0;  // rank of the current G
  double row_scale = 1.0;  // max(1, largest row norm): the scale of rank decisions

  HqpOptions opt;

  void reserve(const HqpProblem& shape) {
    n = shape.n_vars;
    const std::size_t L = shape.levels.size();
    cap.assign(L, 0);
    offset.assign(L + 1, 0);
    max_level_rows = 0;
    for (std::size_t k = 0; k < L; ++k) {
      cap[k] = shape.levels[k].capacity();
      offset[k + 1] = offset[k] + cap[k];
      max_level_rows = std::max(max_level_rows, cap[k]);
    }
    total = offset[L];
    const auto T = static_cast<std::size_t>(total);
    coef.assign(T, nullptr);
    lo.assign(T, 0.0);
    hi.assign(T, 0.0);
    cx.assign(T, 0.0);
    cp.assign(T, 0.0);
    rnorm.assign(T, 0.0);
    unit.assign(T, -1);
    state.assign(T, RowState::Pending);
    side.assign(T, kInside);
    in_w.assign(T, 0);
    hold.assign(T, 0.0);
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
    w.clear();
    w.reserve(T);
    w_tmp.clear();
    w_tmp.reserve(T);
    dot_ptr.assign(T, nullptr);
    dot_gid.assign(T, 0);
    dot_val.assign(T, 0.0);
    warm_side.assign(L + 1, {});
    warm_w.assign(L + 1, {});
    warm_w_side.assign(L + 1, {});
    for (std::size_t k = 0; k <= L; ++k) {
      warm_side[k].assign(k < L ? static_cast<std::size_t>(cap[k]) : 0, kInside);
      warm_w[k].reserve(static_cast<std::size_t>(n));
      warm_w_side[k].reserve(static_cast<std::size_t>(n));
    }
    warm_rows.assign(L + 1, -1);
    warm_feasible.assign(L + 1, 0);
    deferred.clear();
    deferred.reserve(T);

    Z.resize(n, n);
    Ztmp.resize(n, n);
    x.resize(n);
    xhat.resize(n);
    p.resize(n);
    qp.resize(n);
    q.resize(n);
    g.resize(n);
    tmp.resize(n);
    zx.resize(n);
    v.resize(n);
    rhs_b.resize(max_level_rows + n);
    soft_res.resize(std::max<Index>(max_level_rows, 1));
    G.resize(n, std::max<Index>(total, n));
    Y.resize(n, n + 1);  // + 1: solveFreeExplicit carries its particular step as an extra column
    B.resize(max_level_rows + n, n);
    Mhat.resize(n, std::max<Index>(max_level_rows, 1));
    gfull.resize(n);
    unit_seen.assign(static_cast<std::size_t>(n), 0);
    Ft.resize(std::max<Index>(max_level_rows, 1), n);
    tauG.resize(std::max<Index>(total, n));
    normsG.resize(2 * std::max<Index>(total, n));
    permG.resize(std::max<Index>(total, n));
    lsq.resize(max_level_rows + n, n);
  }

  void resetWarm() {
    for (auto& s : warm_side) std::fill(s.begin(), s.end(), kInside);
    for (auto& s : warm_w) s.clear();
    for (auto& s : warm_w_side) s.clear();
    std::fill(warm_rows.begin(), warm_rows.end(), -1);
    std::fill(warm_feasible.begin(), warm_feasible.end(), 0);
  }

  // --- row helpers ----------------------------------------------------------------------------
  Eigen::Map<const VectorXd> rowVec(Index gid) const {
    return Eigen::Map<const VectorXd>(coef[static_cast<std::size_t>(gid)], n);
  }
  double dot(Index gid, const VectorXd& y) const {
    const Index u = unit[static_cast<std::size_t>(gid)];
    if (u >= 0) return y[u];
    return rowVec(gid).dot(y);
  }
  // out[gid] = c_gid·y for every row in ids: unit rows directly, the others in one batched
  // kernel call.
  void rowDots(const std::vector<Index>& ids, const VectorXd& y, std::vector<double>& out) {
    Index m = 0;
    for (Index gid : ids) {
      const auto ug = static_cast<std::size_t>(gid);
      const Index u = unit[ug];
      if (u >= 0) {
        out[ug] = y[u];
        continue;
      }
      dot_ptr[static_cast<std::size_t>(m)] = coef[ug];
      dot_gid[static_cast<std::size_t>(m)] = gid;
      ++m;
    }
    scatterDots(dot_ptr.data(), dot_gid.data(), m, y, out);
  }
  // out[gids[i]] = rows[i]·y for m general rows, in one batched pass.
  void scatterDots(const double* const* rows, const Index* gids, Index m, const VectorXd& y, std::vector<double>& out) {
    dense::dotRows(rows, m, y.data(), n, dot_val.data());
    for (Index i = 0; i < m; ++i) out[static_cast<std::size_t>(gids[i])] = dot_val[static_cast<std::size_t>(i)];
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
    if (unit[ug] >= 0) {
      hard_unit.push_back(gid);
    } else {
      hard_ptr.push_back(coef[ug]);
      hard_gid.push_back(gid);
    }
  }
  void hardTruncate(std::size_t size) {
    std::swap(hard, w_tmp);  // w_tmp is free here (reserved to the same size: no allocation)
    hardClear();
    for (std::size_t i = 0; i < size; ++i) hardPush(w_tmp[i]);
  }
  // out[gid] = c_gid·y for every hard row (rowDots with the split kept up to date).
  void hardDots(const VectorXd& y, std::vector<double>& out) {
    for (Index gid : hard_unit) out[static_cast<std::size_t>(gid)] = y[unit[static_cast<std::size_t>(gid)]];
    scatterDots(hard_ptr.data(), hard_gid.data(), static_cast<Index>(hard_ptr.size()), y, out);
  }
  // Row in the reduced coordinates of Z: out[0..r) = Zᵀ c.
  void reduce(Index gid, double* out) const {
    const Index u = unit[static_cast<std::size_t>(gid)];
    if (z_identity) {
      if (u >= 0) {
        std::fill(out, out + n, 0.0);
        out[u] = 1.0;
      } else {
        std::memcpy(out, coef[static_cast<std::size_t>(gid)], static_cast<std::size_t>(n) * sizeof(double));
      }
    } else if (u >= 0) {
      const double* zu = Z.data() + u;
      const Index ld = Z.outerStride();
      for (Index c = 0; c < r; ++c) out[c] = zu[c * ld];
    } else {
      dense::multiplyTransposed(Z.leftCols(r), coef[static_cast<std::size_t>(gid)], out);
    }
  }
  // Reduced soft row j (position in the soft list) into out: from Mhat when Z is not the
  // identity (reduced once per level), else copied directly.
  void reducedSoft(std::size_t j, double* out) {
    if (z_identity) {
      reduce(soft[j], out);
      return;
    }
    ensureMhat();
    std::memcpy(out, Mhat.col(static_cast<Index>(j)).data(), static_cast<std::size_t>(r) * sizeof(double));
  }
  double feasTol(Index gid, double bound) const {
    return opt.feasibility_tolerance * std::max(1.0, rnorm[static_cast<std::size_t>(gid)]) *
           std::max(1.0, std::abs(bound));
  }
  double bound(Index gid, std::int8_t s) const {
    return s == kUpper ? hi[static_cast<std::size_t>(gid)] : lo[static_cast<std::size_t>(gid)];
  }

  // --- problem intake -------------------------------------------------------------------------
  bool loadRows(const HqpProblem& prob, HqpSolution& sol) {
    bool rejected = false;
    row_scale = 1.0;
    // Squared norms of the general rows in one batched pass (unit rows have norm 1).
    Index m = 0;
    for (std::size_t k = 0; k < prob.levels.size(); ++k) {
      const Level& lv = prob.levels[k];
      for (Index i = 0; i < lv.rows() && i < cap[k]; ++i)
        if (lv.unitIndex(i) < 0) dot_ptr[static_cast<std::size_t>(m++)] = lv.row(i).data();
    }
    dense::squaredNorms(dot_ptr.data(), m, n, dot_val.data());
    m = 0;
    for (std::size_t k = 0; k < prob.levels.size(); ++k) {
      const Level& lv = prob.levels[k];
      auto& rej = sol.levels[k].rejected_rows;
      rej.clear();
      const Index rows = std::min(lv.rows(), cap[k]);
      const auto base = static_cast<std::size_t>(offset[k]);
      for (Index i = 0; i < rows; ++i) {
        const auto gid = base + static_cast<std::size_t>(i);
        const Index ui = lv.unitIndex(i);
        coef[gid] = lv.row(i).data();
        unit[gid] = ui;
        double l = lv.lower(i), u = lv.upper(i);
        // NaN or +inf for non-finite coefficients.
        const double a2 = ui >= 0 ? 1.0 : dot_val[static_cast<std::size_t>(m++)];
        // Valid: a finite norm below 1e100, no NaN bound, l ≤ u, l below +1e100 and u above
        // −1e100 (finite bounds beyond count as infinite, which would make the row impossible).
        if (!(a2 < kHuge * kHuge && l <= u && l < kHuge && u > -kHuge)) {
          state[gid] = RowState::Dropped;
          rej.push_back(i);
          rejected = true;
          continue;
        }
        if (l <= -kHuge) l = -kInf;
        if (u >= kHuge) u = kInf;
        if (l == -kInf && u == kInf) {  // a free row constrains nothing
          state[gid] = RowState::Dropped;
          continue;
        }
        lo[gid] = l;
        hi[gid] = u;
        const double rn = ui >= 0 ? 1.0 : std::sqrt(a2);
        rnorm[gid] = rn;
        row_scale = std::max(row_scale, rn);
        state[gid] = RowState::Pending;
      }
      for (Index i = rows; i < cap[k]; ++i) state[base + static_cast<std::size_t>(i)] = RowState::Dropped;
    }
    return rejected;
  }

  // Reduced rows of the current soft list in Mhat (once per level: Z is fixed within a level).
  void ensureMhat() {
    if (mhat_ready) return;
    for (std::size_t j = 0; j < soft.size(); ++j) reduce(soft[j], Mhat.col(static_cast<Index>(j)).data());
    mhat_ready = true;
  }

  // --- the equality-constrained sub-problem ---------------------------------------------------
  // From x (feasible), the minimiser xhat of the level objective with the working set w held
  // as equalities (and the frozen rows, through Z). Drops linearly dependent working rows.
  void solveEqp(double mu, double lsq_tol) {
    // G: reduced normals of the working set, QR with pivoting to find dependent rows. The
    // level's active rows follow as carried columns (rotated by Qᵀ in the same pass) unless the
    // working set can fix every free direction (then they are not needed, see below).
    const auto mw = static_cast<Index>(w.size());
    for (Index j = 0; j < mw; ++j) reduce(w[static_cast<std::size_t>(j)], G.col(j).data());
    // With few free directions left for many active rows (a task level under a large working
    // set), the explicit nullspace basis N of the working set is cheaper than rotating every
    // active row through the QR: the least-squares block A·N (the same matrix as the rotated
    // rows' tails) is then formed by batched row products.
    Index n_active = 0;
    for (Index gid : soft) n_active += side[static_cast<std::size_t>(gid)] != kInside;
    const bool explicit_null = opt.fast_paths && mu == 0.0 && mw > 0 && mw < r && 2 * (r - mw) < n_active;
    Index ma = 0;
    if (mw < r && !explicit_null) {
      for (std::size_t j = 0; j < soft.size(); ++j) {
        if (side[static_cast<std::size_t>(soft[j])] == kInside) continue;
        reducedSoft(j, G.col(mw + ma).data());
        ++ma;
      }
    }
    rho = mw == 0 ? 0
                  : dense::qr(G.topLeftCorner(r, mw + ma), tauG.data(), permG.data(), normsG.data(),
                              opt.rank_tolerance * row_scale, true, ma);
    if (mw > 0) {
      // Reorder w like the QR columns and drop the dependent tail.
      w_tmp.assign(w.begin(), w.end());
      for (Index j = 0; j < mw; ++j) {
        const Index gid = w_tmp[static_cast<std::size_t>(permG[j])];
        if (j < rho) {
          w[static_cast<std::size_t>(j)] = gid;
        } else {
          in_w[static_cast<std::size_t>(gid)] = 0;
        }
      }
      w.resize(static_cast<std::size_t>(rho));
    }
    // Particular step: with G P = Q R, q = Q [s1; v] where R11ᵀ s1 = (bound − c·x) fixes the
    // working rows and v ∈ R^s (s = r − rho) ranges over their nullspace. Least-squares rows
    // are rotated by Qᵀ instead of forming the nullspace basis.
    for (Index j = 0; j < rho; ++j) {
      const Index gid = w[static_cast<std::size_t>(j)];
      qp[j] = hold[static_cast<std::size_t>(gid)] - cx[static_cast<std::size_t>(gid)];
    }
    auto Gb = G.topLeftCorner(r, std::max<Index>(mw, 0));
    if (rho > 0) dense::solveUpperTransposed(Gb, rho, qp.head(rho));
    const Index s = r - rho;
    if (explicit_null && s > 0) {
      solveFreeExplicit(s, lsq_tol);
      return;
    }
    // Least squares over the free directions: active soft rows, then damping rows (none when
    // the working set fixes every direction: the rows need not be rotated then).
    Index mb = 0;
    Index carried = 0;
    for (std::size_t j = 0; s > 0 && j < soft.size(); ++j) {
      const Index gid = soft[j];
      const auto sg = side[static_cast<std::size_t>(gid)];
      if (sg == kInside) continue;
      auto t = tmp.head(r);
      if (carried < ma) {
        t = G.col(mw + carried).head(r);
        ++carried;
      } else {
        // The working set was dependent (rho < r ≤ mw): rotate here.
        reducedSoft(j, t.data());
        if (rho > 0) dense::applyQt(Gb, tauG.data(), rho, t);
      }
      B.row(mb).head(s) = t.segment(rho, s).transpose();
      rhs_b[mb] = bound(gid, sg) - cx[static_cast<std::size_t>(gid)] - t.head(rho).dot(qp.head(rho));
      ++mb;
    }
    if (mu > 0.0 && s > 0) {
      // μ²||x + Z q||² = μ²||Qᵀ Zᵀx + [s1; v]||² + const.
      if (z_identity) {
        zx.head(r) = x;
      } else {
        zx.head(r).noalias() = Z.leftCols(r).transpose().lazyProduct(x);
      }
      if (rho > 0) dense::applyQt(Gb, tauG.data(), rho, zx.head(r));
      B.block(mb, 0, s, s).setIdentity();
      B.block(mb, 0, s, s) *= mu;
      rhs_b.segment(mb, s) = -mu * zx.segment(rho, s);
      mb += s;
    }
    v.head(s).setZero();
    if (s > 0 && mb > 0)
      dense::minNormLeastSquares(B.topLeftCorner(mb, s), rhs_b.head(mb), lsq_tol, lsq, v.head(s));
    q.head(rho) = qp.head(rho);
    q.segment(rho, s) = v.head(s);
    if (rho > 0) dense::applyQ(Gb, tauG.data(), rho, q.head(r));
    if (z_identity) {
      p = q;
    } else {
      dense::multiply(Z.leftCols(r), q.data(), p.data());
    }
    xhat = x + p;
  }

  // The free part of solveEqp through an explicit basis (undamped; rho working rows factored in
  // G, qp holds s1): N = Q[:, rho..r) spans the working set's nullspace in reduced coordinates,
  // the particular step is q0 = Q [s1; 0], and v minimises ||A N v − (b − c·x − A q0)|| over the
  // active soft rows A (reduced). Then q = q0 + N v. Mathematically the same least-squares
  // problem as with the rotated rows (Qᵀaᵀ = [a·Q1; Nᵀaᵀ]).
  void solveFreeExplicit(Index s, double lsq_tol) {
    auto Gb = G.topLeftCorner(r, rho);
    // N and q0 in one pass over the reflectors: column s of the block is [s1; 0].
    auto Nq = Y.topLeftCorner(r, s + 1);
    Nq.setZero();
    for (Index c = 0; c < s; ++c) Nq(rho + c, c) = 1.0;
    Nq.col(s).head(rho) = qp.head(rho);
    dense::applyQColumns(Gb, tauG.data(), rho, Nq);
    auto N = Y.topLeftCorner(r, s);
    q.head(r) = Nq.col(s);
    Index mb = 0;
    for (std::size_t j = 0; j < soft.size(); ++j) {
      const Index gid = soft[j];
      if (side[static_cast<std::size_t>(gid)] == kInside) continue;
      if (z_identity) {
        dot_ptr[static_cast<std::size_t>(mb)] = coef[static_cast<std::size_t>(gid)];
      } else {
        ensureMhat();
        dot_ptr[static_cast<std::size_t>(mb)] = Mhat.col(static_cast<Index>(j)).data();
      }
      dot_gid[static_cast<std::size_t>(mb)] = gid;
      ++mb;
    }
    for (Index c = 0; c < s; ++c) dense::dotRows(dot_ptr.data(), mb, N.col(c).data(), r, B.col(c).data());
    dense::dotRows(dot_ptr.data(), mb, q.data(), r, soft_res.data());
    for (Index i = 0; i < mb; ++i) {
      const Index gid = dot_gid[static_cast<std::size_t>(i)];
      const auto ug = static_cast<std::size_t>(gid);
      rhs_b[i] = bound(gid, side[ug]) - cx[ug] - soft_res[i];
    }
    v.head(s).setZero();
    if (mb > 0) dense::minNormLeastSquares(B.topLeftCorner(mb, s), rhs_b.head(mb), lsq_tol, lsq, v.head(s));
    dense::multiply(N, v.data(), tmp.data());
    q.head(r) += tmp.head(r);
    if (z_identity) {
      p = q;
    } else {
      dense::multiply(Z.leftCols(r), q.data(), p.data());
    }
    xhat = x + p;
  }

  // Lagrange multipliers of the working set at xhat: G λ = ∇f (reduced). Written into tmp.
  void multipliers(double mu) {
    // ∇ of ½||w||² over the active rows: Σ residual · row in x coordinates (unit rows scattered,
    // the others in one batched pass), then reduced by Zᵀ. This needs no reduced rows (Mhat).
    Index m = 0;
    for (Index gid : soft) {
      const auto ug = static_cast<std::size_t>(gid);
      const auto sg = side[ug];
      if (sg == kInside || unit[ug] >= 0) continue;
      dot_ptr[static_cast<std::size_t>(m)] = coef[ug];
      dot_val[static_cast<std::size_t>(m)] = cx[ug] - bound(gid, sg);
      ++m;
    }
    dense::combineRows(dot_ptr.data(), dot_val.data(), m, n, gfull.data());
    for (Index gid : soft) {
      const auto ug = static_cast<std::size_t>(gid);
      const auto sg = side[ug];
      if (sg == kInside || unit[ug] < 0) continue;
      gfull[unit[ug]] += cx[ug] - bound(gid, sg);
    }
    if (z_identity) {
      g.head(r) = gfull;
    } else {
      dense::multiplyTransposed(Z.leftCols(r), gfull.data(), g.data());
    }
    if (mu > 0.0) {
      if (z_identity) {
        g.head(r) += mu * mu * x;
      } else {
        g.head(r).noalias() += (mu * mu) * Z.leftCols(r).transpose().lazyProduct(x);
      }
    }
    if (rho == 0) return;
    auto Gb = G.topLeftCorner(r, rho);
    tmp.head(r) = g.head(r);
    dense::applyQt(Gb, tauG.data(), rho, tmp.head(r));
    dense::solveUpper(Gb, rho, tmp.head(r));
  }

  // The speculative first jump: x + p (p from solveEqp) is taken whole if it satisfies every
  // hard row outside the working set and every inside level row (within the feasibility
  // tolerance; the bounds of hard rows are widened over the rounding, as after a level).
  // Otherwise nothing changes and false is returned.
  bool acceptJump() {
    hardDots(p, cp);
    rowDots(soft, p, cp);
    for (Index gid : hard) {
      const auto ug = static_cast<std::size_t>(gid);
      const double c = cx[ug] + cp[ug];
      cp[ug] = c;
      if (in_w[ug]) continue;
      if ((c > hi[ug] && c - hi[ug] > feasTol(gid, hi[ug])) || (c < lo[ug] && lo[ug] - c > feasTol(gid, lo[ug])))
        return false;
    }
    for (Index gid : soft) {
      const auto ug = static_cast<std::size_t>(gid);
      const double c = cx[ug] + cp[ug];
      cp[ug] = c;
      if (side[ug] != kInside) continue;
      if ((c > hi[ug] && c - hi[ug] > feasTol(gid, hi[ug])) || (c < lo[ug] && lo[ug] - c > feasTol(gid, lo[ug])))
        return false;
    }
    for (Index gid : hard) {
      const auto ug = static_cast<std::size_t>(gid);
      cx[ug] = cp[ug];
      if (!in_w[ug]) {
        lo[ug] = std::min(lo[ug], cx[ug]);
        hi[ug] = std::max(hi[ug], cx[ug]);
      }
    }
    for (Index gid : soft) cx[static_cast<std::size_t>(gid)] = cp[static_cast<std::size_t>(gid)];
    x = xhat;
    return true;
  }

  // Primal active-set method for one level. OutOfIterations: the budget ran out (x is then the
  // last feasible iterate). speculative: the hard rows need not hold at x; the warm working set
  // and sides are tried in one jump that must land feasible (acceptJump), else Rejected.
  Outcome solveLevel(std::size_t k, double mu, int& iters, bool speculative) {
    const bool warm = opt.warm_start;
    // Soft rows: reduced normals, and sides (warm or from the violation at x).
    double sscale = std::max(1.0, mu);
    for (std::size_t j = 0; j < soft.size(); ++j) {
      const Index gid = soft[j];
      const auto ug = static_cast<std::size_t>(gid);
      sscale = std::max(sscale, rnorm[ug]);
      const double c = cx[ug];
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
    // Working set: warm rows that are still hard, independent (checked by the QR), ≤ r of them.
    w.clear();
    if (warm) {
      for (std::size_t j = 0; j < warm_w[k].size() && static_cast<Index>(w.size()) < r; ++j) {
        const Index gid = warm_w[k][j];
        const auto ug = static_cast<std::size_t>(gid);
        if (gid >= total || state[ug] != RowState::Hard || in_w[ug]) continue;
        const auto sd = warm_w_side[k][j];
        if (std::abs(bound(gid, sd)) == kInf) continue;
        w.push_back(gid);
        side[ug] = sd;
        in_w[ug] = 1;
        hold[ug] = bound(gid, sd);
      }
    }
    const double lsq_tol = opt.rank_tolerance * std::max(sscale, row_scale);
    bool first = true;
    bool ok = true;
    // x is the minimiser of the sub-problem of the current working set (skip to the multipliers).
    bool at_min = false;
    if (speculative) {
      if (r == 0 || iters >= opt.max_iterations) return Outcome::Rejected;
      ++iters;
      solveEqp(mu, lsq_tol);
      if (!acceptJump()) {
        for (Index gid : w) in_w[static_cast<std::size_t>(gid)] = 0;
        w.clear();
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
      if (r == 0) break;
      if (!at_min) {
        if (iters >= opt.max_iterations) {
          ok = false;
          break;
        }
        ++iters;
        solveEqp(mu, lsq_tol);
        // Ratio test along p over inactive hard rows and inside soft rows. A row whose direction
        // is below the rank threshold cannot block: the QR would drop it as dependent again.
        const double pn = p.norm();
        // A row blocks only if the step moves along it by more than rounding: with a relative
        // threshold a row that the QR would drop as dependent of the working set (a·p ≈ 0 up to
        // rounding) cannot be added again and again at alpha = 0.
        const double eps = std::max(2.0 * opt.rank_tolerance * row_scale, 1e-9) * pn;
        // With the working set fixing every free direction (rho == r) the step only corrects
        // rounding; treating it as a move would add dependent rows at alpha = 0 and cycle.
        const bool zero_step = pn <= 1e-11 * (1.0 + x.norm()) || (!first && rho == r);
        double alpha = 1.0;
        Index block = -1;
        std::int8_t block_side = kInside;
        hardDots(p, cp);
        rowDots(soft, p, cp);
        auto test = [&](Index gid) {
          const auto ug = static_cast<std::size_t>(gid);
          const double d = cp[ug];
          if (zero_step) return;
          // Bland's rule in degenerate runs: among zero-length blocks take the lowest row id.
          auto take = [&](double a, std::int8_t sd) {
            if (a < alpha || (bland && a <= 0.0 && alpha <= 0.0 && gid < block)) {
              alpha = a;
              block = gid;
              block_side = sd;
            }
          };
          const double e = eps * std::max(1.0, rnorm[ug]);
          if (d > e && hi[ug] < kInf) {
            const double slack = expand * std::max(1.0, std::abs(hi[ug]));
            take(std::max(0.0, (hi[ug] + slack - cx[ug]) / d), kUpper);
          } else if (d < -e && lo[ug] > -kInf) {
            const double slack = expand * std::max(1.0, std::abs(lo[ug]));
            take(std::max(0.0, (lo[ug] - slack - cx[ug]) / d), kLower);
          }
        };
        for (Index gid : hard)
          if (!in_w[static_cast<std::size_t>(gid)]) test(gid);
        for (Index gid : soft)
          if (side[static_cast<std::size_t>(gid)] == kInside) test(gid);
        // Move.
        for (Index gid : hard) cx[static_cast<std::size_t>(gid)] += alpha * cp[static_cast<std::size_t>(gid)];
        for (Index gid : soft) cx[static_cast<std::size_t>(gid)] += alpha * cp[static_cast<std::size_t>(gid)];
        if (alpha >= 1.0) {
          x = xhat;
        } else {
          x += alpha * p;
        }
        // No progress (a zero-length block, or a step that only corrects rounding) keeps the
        // count; only a real move resets it. After three, Bland's rule breaks the cycle.
        const bool moved = !zero_step && alpha > 0.0;
        degenerate = moved ? 0 : degenerate + 1;
        bland = bland || degenerate > 2;
        if (bland) expand = std::min(expand + 0.01 * opt.feasibility_tolerance, 0.5 * opt.feasibility_tolerance);
        if (block >= 0) {
          const auto ub = static_cast<std::size_t>(block);
          if (first) {
            // A warm working set need not be tight short of xhat: keep only the tight rows.
            std::size_t keep = 0;
            for (Index gid : w) {
              const auto ug = static_cast<std::size_t>(gid);
              const double b = bound(gid, side[ug]);
              if (std::abs(cx[ug] - b) <= feasTol(gid, b)) {
                w[keep++] = gid;
              } else {
                in_w[ug] = 0;
              }
            }
            w.resize(keep);
          }
          if (state[ub] == RowState::Hard) {
            w.push_back(block);
            in_w[ub] = 1;
            side[ub] = block_side;
            hold[ub] = cx[ub];
          } else {
            side[ub] = block_side;
          }
          first = false;
          continue;
        }
      }
      at_min = false;
      first = false;
      // At the sub-problem minimiser: optimal unless a multiplier has the wrong sign.
      multipliers(mu);
      const double dual_tol = 1e-10 * std::max(1.0, g.head(r).lpNorm<Eigen::Infinity>());
      double worst = 0.0;
      Index worst_gid = -1;
      for (Index j = 0; j < rho; ++j) {
        const Index gid = w[static_cast<std::size_t>(j)];
        const auto sd = side[static_cast<std::size_t>(gid)];
        const double lam = tmp[j] * (sd == kUpper ? 1.0 : -1.0);  // > 0 means wrong sign
        const double score = lam * rnorm[static_cast<std::size_t>(gid)];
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
        const double wv = (cx[ug] - b) * (sd == kUpper ? -1.0 : 1.0);  // > 0 means wrong sign
        const double score = wv * std::max(1.0, rnorm[ug]);
        if (wv > feasTol(gid, b) && (bland ? (worst_gid < 0 || gid < worst_gid) : score > worst)) {
          worst = score;
          worst_gid = gid;
        }
      }
      if (worst_gid < 0) break;
      const auto uw = static_cast<std::size_t>(worst_gid);
      if (state[uw] == RowState::Hard) {
        in_w[uw] = 0;
        w.erase(std::find(w.begin(), w.end(), worst_gid));
      } else {
        const double c = cx[uw];
        side[uw] = c > hi[uw] ? kUpper : (c < lo[uw] ? kLower : kInside);
      }
    }
    // Remember the working set for the next solve.
    if (k < warm_side.size()) {
      for (std::size_t j = 0; j < soft.size() && j < warm_side[k].size(); ++j)
        warm_side[k][j] = side[static_cast<std::size_t>(soft[j])];
      warm_w[k].clear();
      warm_w_side[k].clear();
      for (Index gid : w) {
        if (warm_w[k].size() >= static_cast<std::size_t>(n)) break;
        warm_w[k].push_back(gid);
        warm_w_side[k].push_back(side[static_cast<std::size_t>(gid)]);
      }
    }
    for (Index gid : w) in_w[static_cast<std::size_t>(gid)] = 0;
    w.clear();
    return ok ? Outcome::Done : Outcome::OutOfIterations;
  }

  // Every row of the current level holds at x (within the feasibility tolerance).
  bool satisfiedAtX() const {
    for (Index gid : soft) {
      const auto ug = static_cast<std::size_t>(gid);
      const double c = cx[ug];
      if ((c > hi[ug] && c - hi[ug] > feasTol(gid, hi[ug])) || (c < lo[ug] && lo[ug] - c > feasTol(gid, lo[ug])))
        return false;
    }
    return true;
  }

  // After level k: freeze equality rows and violated rows at their values (nullspace update),
  // keep satisfied inequality rows as hard constraints for the levels below.
  void freezeLevel() {
    frozen_new.clear();
    frozen_pos.clear();
    double fscale = 1.0;
    for (std::size_t j = 0; j < soft.size(); ++j) {
      const Index gid = soft[j];
      const auto ug = static_cast<std::size_t>(gid);
      const double c = cx[ug];
      const double viol = violation(c, lo[ug], hi[ug]);
      if (lo[ug] == hi[ug] || std::abs(viol) > feasTol(gid, viol > 0 ? hi[ug] : lo[ug])) {
        state[ug] = RowState::Frozen;
        frozen_new.push_back(gid);
        frozen_pos.push_back(static_cast<Index>(j));
        fscale = std::max(fscale, rnorm[ug]);
      } else {
        state[ug] = RowState::Hard;
        lo[ug] = std::min(lo[ug], c);
        hi[ug] = std::max(hi[ug], c);
        hardPush(gid);
      }
    }
    if (frozen_new.empty() || r == 0) {
      mhat_ready = false;
      return;
    }
    const auto f = static_cast<Index>(frozen_new.size());
    if (opt.fast_paths && f >= n) {
      // Unit rows for every variable among the frozen rows (a posture level at the bottom of the
      // stack): their span is all of R^n, so the reduced frozen rows contain Zᵀ, whose rows are
      // orthonormal: full rank r, every direction frozen (the rank test below would say the same,
      // its threshold is far below 1). No factorisation needed.
      Index covered = 0;
      for (Index gid : frozen_new) {
        const Index u = unit[static_cast<std::size_t>(gid)];
        if (u >= 0 && !unit_seen[static_cast<std::size_t>(u)]) {
          unit_seen[static_cast<std::size_t>(u)] = 1;
          ++covered;
        }
      }
      for (Index gid : frozen_new) {
        const Index u = unit[static_cast<std::size_t>(gid)];
        if (u >= 0) unit_seen[static_cast<std::size_t>(u)] = 0;
      }
      if (covered == n) {
        mhat_ready = false;
        r = 0;
        z_identity = false;
        return;
      }
    }
    // G is free here; use it for the reduced frozen rows (r × f), taken from Mhat when the
    // level's solve left them there.
    for (Index j = 0; j < f; ++j) {
      if (mhat_ready) {
        std::memcpy(G.col(j).data(), Mhat.col(frozen_pos[static_cast<std::size_t>(j)]).data(),
                    static_cast<std::size_t>(r) * sizeof(double));
      } else {
        reduce(frozen_new[static_cast<std::size_t>(j)], G.col(j).data());
      }
    }
    mhat_ready = false;
    const double ftol = opt.rank_tolerance * std::max(fscale, row_scale);
    if (f >= r) {
      // At least as many frozen rows as free directions: first the cheaper rank test on the
      // transpose (r reflectors over f-long columns instead of r over f columns); full rank
      // freezes every direction and no nullspace basis is needed.
      auto Fb = Ft.topLeftCorner(f, r);
      Fb = G.topLeftCorner(r, f).transpose();
      if (dense::qr(Fb, tauG.data(), permG.data(), normsG.data(), ftol, true) == r) {
        r = 0;
        z_identity = false;
        return;
      }
    }
    auto Gb = G.topLeftCorner(r, f);
    const Index rk = dense::qr(Gb, tauG.data(), permG.data(), normsG.data(), ftol, true);
    if (rk == 0) return;
    const Index s = r - rk;
    if (s == 0) {
      r = 0;
      z_identity = false;
      return;
    }
    // The nullspace of the reduced frozen rows: the last s columns of Q.
    // Built in place in Z when Z was the identity (r = n then).
    auto Ys = z_identity ? Z.topLeftCorner(r, s) : Y.topLeftCorner(r, s);
    Ys.setZero();
    for (Index c = 0; c < s; ++c) Ys(rk + c, c) = 1.0;
    dense::applyQColumns(Gb, tauG.data(), rk, Ys);
    if (z_identity) {
      z_identity = false;
    } else {
      for (Index c = 0; c < s; ++c) dense::multiply(Z.leftCols(r), Y.col(c).data(), Ztmp.col(c).data());
      Z.leftCols(s) = Ztmp.leftCols(s);
    }
    r = s;
  }

  // tracked: cx holds the value at sol.x of every hard row and of the rows of the level being
  // solved (updated with every step), so only frozen rows and rows of levels not reached need a
  // product. (Frozen rows keep their value only up to the rank threshold when they were
  // dependent.)
  void fillResults(const HqpProblem& prob, HqpSolution& sol, bool tracked) {
    // Row values at x: unit rows directly, the others in one batched pass.
    Index m = 0;
    for (std::size_t k = 0; k < prob.levels.size(); ++k) {
      for (Index i = 0; i < prob.levels[k].rows(); ++i) {
        const auto gid = static_cast<std::size_t>(offset[k] + i);
        if (state[gid] == RowState::Dropped) continue;
        if (tracked && (state[gid] == RowState::Hard || state[gid] == RowState::Soft)) {
          cp[gid] = cx[gid];
          continue;
        }
        const Index u = unit[gid];
        if (u >= 0) {
          cp[gid] = sol.x[u];
        } else {
          dot_ptr[static_cast<std::size_t>(m)] = coef[gid];
          dot_gid[static_cast<std::size_t>(m)] = static_cast<Index>(gid);
          ++m;
        }
      }
    }
    scatterDots(dot_ptr.data(), dot_gid.data(), m, sol.x, cp);
    for (std::size_t k = 0; k < prob.levels.size(); ++k) {
      const Level& lv = prob.levels[k];
      auto& res = sol.levels[k];
      res.active.clear();
      double ss = 0.0;
      for (Index i = 0; i < lv.rows(); ++i) {
        const auto gid = static_cast<std::size_t>(offset[k] + i);
        if (state[gid] == RowState::Dropped) continue;
        const double l = lv.lower(i), u = lv.upper(i);
        const double c = cp[gid];
        const double vv = violation(c, l, u);
        ss += vv * vv;
        if (l == u) {
          res.active.push_back({i, Side::Equal});
          continue;
        }
        const double tl = opt.feasibility_tolerance * std::max(1.0, rnorm[gid]) * std::max(1.0, std::abs(c));
        if (c >= u - tl) {
          res.active.push_back({i, Side::Upper});
        } else if (c <= l + tl) {
          res.active.push_back({i, Side::Lower});
        }
      }
      res.residual_norm = std::sqrt(ss);
    }
  }

  Status solve(const HqpProblem& prob, HqpSolution& sol) {
    const std::size_t L = prob.levels.size();
    bool shape_ok = prob.n_vars == n && L == cap.size() && sol.levels.size() == L &&
                    sol.x.size() == n;
    for (std::size_t k = 0; shape_ok && k < L; ++k)
      shape_ok = prob.levels[k].numVars() == n && prob.levels[k].capacity() <= cap[k];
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
    r = n;
    z_identity = true;
    x.setZero();
    int iters = 0;
    bool ok = true;
    sol.levels_solved = 0;
    auto gather = [&](std::size_t k) {
      soft.clear();
      mhat_ready = false;
      for (Index i = 0; i < prob.levels[k].rows(); ++i) {
        const Index gid = offset[k] + i;
        const auto ug = static_cast<std::size_t>(gid);
        if (state[ug] != RowState::Pending) continue;
        state[ug] = RowState::Soft;
        soft.push_back(gid);
      }
      // Every row is 0 at x = 0 (the levels before the first move).
      if (x.isZero(0.0)) {
        for (Index gid : soft) cx[static_cast<std::size_t>(gid)] = 0.0;
      } else {
        rowDots(soft, x, cx);
      }
    };
    auto damping = [&](std::size_t k) {
      const double mu = prob.levels[k].damping;
      return std::isfinite(mu) && mu > 0.0 ? std::min(mu, kMaxDamping) : 0.0;
    };
    bool defer = opt.warm_start;
    std::size_t k = 0;
    while (k < L && ok) {
      gather(k);
      hardDots(x, cx);
      if (soft.empty()) {
        warm_feasible[k] = 1;
        sol.levels_solved = static_cast<int>(k) + 1;
        ++k;
        continue;
      }
      const double mu = damping(k);
      // An undamped level that x already satisfies is optimal (zero violation) as it is.
      if (mu == 0.0 && satisfiedAtX()) {
        freezeLevel();
        warm_feasible[k] = frozen_new.empty();
        sol.levels_solved = static_cast<int>(k) + 1;
        ++k;
        continue;
      }
      // Deferral: levels of inequalities that ended satisfied last time need no solve of their
      // own if the warm jump of the first level below them satisfies them too. Their rows are
      // made hard at once; an accepted jump proves their optimal violation zero. If the jump is
      // rejected they are solved normally (and nothing more is deferred in this solve).
      auto deferrable = [&](std::size_t j) {
        if (!warm_feasible[j] || damping(j) != 0.0) return false;
        for (Index gid : soft)
          if (!(lo[static_cast<std::size_t>(gid)] < hi[static_cast<std::size_t>(gid)])) return false;
        return true;
      };
      if (defer && k + 1 < L && deferrable(k)) {
        deferred.clear();
        const std::size_t hard_before = hard.size();
        const std::size_t level_k_rows = soft.size();
        std::size_t j = k;
        while (j + 1 < L && (j == k || deferrable(j))) {
          for (Index gid : soft) {
            state[static_cast<std::size_t>(gid)] = RowState::Hard;
            hardPush(gid);
            deferred.push_back(gid);
          }
          gather(++j);
        }
        if (!soft.empty()) {
          const Outcome o = solveLevel(j, damping(j), iters, true);
          if (o != Outcome::Rejected) {
            ok = o == Outcome::Done;
            sol.levels_solved = static_cast<int>(j);
            if (ok) {
              freezeLevel();
              warm_feasible[j] = frozen_new.empty();
              sol.levels_solved = static_cast<int>(j) + 1;
            }
            k = j + 1;
            continue;
          }
        }
        for (Index gid : soft) state[static_cast<std::size_t>(gid)] = RowState::Pending;
        hardTruncate(hard_before);
        for (std::size_t i = 0; i < deferred.size(); ++i)
          state[static_cast<std::size_t>(deferred[i])] = i < level_k_rows ? RowState::Soft : RowState::Pending;
        soft.assign(deferred.begin(), deferred.begin() + static_cast<std::ptrdiff_t>(level_k_rows));
        mhat_ready = false;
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
    if (ok && r > 0) {
      // Tie-break: minimum ||x|| over what the levels left free.
      soft.clear();
      mhat_ready = false;
      hardDots(x, cx);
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
};

HqpSolver::HqpSolver(HqpOptions options) : options_(options), impl_(std::make_unique<Impl>()) {}
HqpSolver::~HqpSolver() = default;
HqpSolver::HqpSolver(HqpSolver&&) noexcept = default;
HqpSolver& HqpSolver::operator=(HqpSolver&&) noexcept = default;

void HqpSolver::reserve(const HqpProblem& shape) {
  impl_->reserve(shape);
}

HqpSolution HqpSolver::makeSolution() const {
  HqpSolution sol;
  sol.x = VectorXd::Zero(impl_->n);
  sol.levels.resize(impl_->cap.size());
  for (std::size_t k = 0; k < impl_->cap.size(); ++k) {
    sol.levels[k].active.reserve(static_cast<std::size_t>(impl_->cap[k]));
    sol.levels[k].rejected_rows.reserve(static_cast<std::size_t>(impl_->cap[k]));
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
