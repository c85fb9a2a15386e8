#pragma once
// An independent reference for capstack::solver on problems of control-loop size (tens of
// variables, ~100 rows), where the enumeration reference of solver_hqp_test cannot go: a plain
// cascade of dense, strictly convex QPs, each solved from scratch by the dual active-set method
// of Goldfarb & Idnani (1983). It shares nothing with the solver but the problem type.
//
// Level k, variables z = (x, w) with one slack w_i per inequality row of the level:
//   min ½||A_eq x − b||² + ½||w||² + ½(μ_k² + δ)||x||²
//   s.t. l_i ≤ a_i·x − w_i ≤ u_i (level inequality rows),
//        rows of upper levels held in the band they reached: rows left violated or equalities
//        as equalities at their value, satisfied inequality rows as inequalities.
// δ (tiny) makes every QP strictly convex, as the dual method needs; the implicit last level
// min ||x|| resolves what freedom is left, as in the solver. Allocates freely: reference only.

#include "capstack/solver/hqp.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace capstack::reference {

// min ½ zᵀHz + gᵀz  s.t.  E z = e,  C z ≥ c  (constraints as rows). H symmetric positive
// definite. Returns false when the constraints are infeasible. Equality rows that depend on
// earlier ones are skipped when consistent.
inline bool solveDenseQp(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& E,
                         const Eigen::VectorXd& e, const Eigen::MatrixXd& C, const Eigen::VectorXd& c,
                         Eigen::VectorXd& z) {
  using Eigen::Index;
  using Eigen::MatrixXd;
  using Eigen::VectorXd;
  const Index n = H.rows();
  const Eigen::LLT<MatrixXd> llt(H);
  if (llt.info() != Eigen::Success) return false;
  // J = L⁻ᵀ, so J Jᵀ = H⁻¹; Jᵀ N = [R; 0] for the active normals N.
  MatrixXd J = llt.matrixU().solve(MatrixXd::Identity(n, n));
  MatrixXd R = MatrixXd::Zero(n, n);
  VectorXd u(n);                  // multipliers of the active constraints
  std::vector<Index> active;      // >= 0: inequality row; < 0: equality row −1−i
  z = -(J * (J.transpose() * g));
  Index q = 0;
  const double eps = std::numeric_limits<double>::epsilon();

  auto add = [&](VectorXd d) {  // d = Jᵀ n_p; rotates J so that d = [R(:,q); h; 0]
    for (Index j = n - 1; j > q; --j) {
      const double a = d[j - 1], b = d[j];
      if (b == 0.0) continue;
      const double h = std::hypot(a, b);
      const double cs = a / h, sn = b / h;
      d[j - 1] = h;
      d[j] = 0.0;
      const VectorXd c1 = J.col(j - 1), c2 = J.col(j);
      J.col(j - 1) = cs * c1 + sn * c2;
      J.col(j) = -sn * c1 + cs * c2;
    }
    R.col(q).head(q + 1) = d.head(q + 1);
    ++q;
  };
  auto drop = [&](Index l) {  // remove active constraint l, restore R upper triangular
    for (Index j = l; j + 1 < q; ++j) {
      R.col(j) = R.col(j + 1);
      u[j] = u[j + 1];
      active[static_cast<std::size_t>(j)] = active[static_cast<std::size_t>(j + 1)];
    }
    active.pop_back();
    --q;
    R.col(q).setZero();
    for (Index j = l; j < q; ++j) {
      const double a = R(j, j), b = R(j + 1, j);
      if (b == 0.0) continue;
      const double h = std::hypot(a, b);
      const double cs = a / h, sn = b / h;
      for (Index k = j; k < q; ++k) {
        const double r1 = R(j, k), r2 = R(j + 1, k);
        R(j, k) = cs * r1 + sn * r2;
        R(j + 1, k) = -sn * r1 + cs * r2;
      }
      const VectorXd c1 = J.col(j), c2 = J.col(j + 1);
      J.col(j) = cs * c1 + sn * c2;
      J.col(j + 1) = -sn * c1 + cs * c2;
    }
  };
  // Step directions for normal np: primal z_step, dual r (R r = d1).
  auto directions = [&](const VectorXd& np, VectorXd& d, VectorXd& zs, VectorXd& r) {
    d = J.transpose() * np;
    zs = J.rightCols(n - q) * d.tail(n - q);
    r = R.topLeftCorner(q, q).triangularView<Eigen::Upper>().solve(d.head(q));
  };
  VectorXd d, zs, r;
  for (Index i = 0; i < E.rows(); ++i) {
    const VectorXd np = E.row(i).transpose();
    directions(np, d, zs, r);
    const double res = np.dot(z) - e[i];
    const double zn = zs.dot(np);
    const double scale = std::max(1.0, np.norm()) * std::max(1.0, std::abs(e[i]));
    if (q >= n || zn <= 1e3 * eps * np.squaredNorm()) {
      if (std::abs(res) > 1e-8 * scale) return false;  // dependent and inconsistent
      continue;
    }
    const double t = -res / zn;
    z += t * zs;
    u.head(q) -= t * r;
    u[q] = t;
    active.push_back(-1 - i);
    add(d);
  }
  const Index m = C.rows();
  std::vector<char> is_active(static_cast<std::size_t>(m), 0);
  for (int guard = 0; guard < 100 * (m + n + 10); ++guard) {
    Index p = -1;
    double worst = 0.0;
    for (Index i = 0; i < m; ++i) {
      if (is_active[static_cast<std::size_t>(i)]) continue;
      const double s = C.row(i).dot(z) - c[i];
      const double tol = 1e-10 * std::max(1.0, C.row(i).norm()) * std::max(1.0, std::abs(c[i]));
      if (s < -tol && s < worst) {
        worst = s;
        p = i;
      }
    }
    if (p < 0) return true;
    const VectorXd np = C.row(p).transpose();
    double up = 0.0;
    while (true) {
      directions(np, d, zs, r);
      double t1 = std::numeric_limits<double>::infinity();
      Index l = -1;
      for (Index k = 0; k < q; ++k) {
        if (active[static_cast<std::size_t>(k)] < 0 || r[k] <= 0.0) continue;
        if (u[k] / r[k] < t1) {
          t1 = u[k] / r[k];
          l = k;
        }
      }
      const double zn = zs.dot(np);
      const double s = np.dot(z) - c[p];
      const double t2 = (q < n && zn > 1e3 * eps * np.squaredNorm()) ? -s / zn : std::numeric_limits<double>::infinity();
      const double t = std::min(t1, t2);
      if (!std::isfinite(t)) return false;
      if (std::isfinite(t2)) z += t * zs;
      u.head(q) -= t * r;
      up += t;
      if (t == t2) {
        u[q] = up;
        active.push_back(p);
        is_active[static_cast<std::size_t>(p)] = 1;
        add(d);
        break;
      }
      is_active[static_cast<std::size_t>(active[static_cast<std::size_t>(l)])] = 0;
      drop(l);
      if (np.dot(z) - c[p] >= 0.0) break;
    }
  }
  return false;  // no convergence within the guard: report as failure
}

struct CascadeResult {
  bool ok = false;
  Eigen::VectorXd x;
  std::vector<double> residual_norm;  // ||w_k|| per level
  int failed_level = -1;              // the level whose QP failed (levels.size(): the tie-break)
};

inline double rowViolation(double v, double l, double u) { return v > u ? v - u : (v < l ? v - l : 0.0); }

// Solves the whole problem from scratch. delta: regularisation of every level QP (relative to 1).
inline CascadeResult solveCascade(const solver::HqpProblem& prob, double delta = 1e-10) {
  using Eigen::Index;
  using Eigen::MatrixXd;
  using Eigen::VectorXd;
  const Index n = prob.n_vars;
  CascadeResult out;
  out.x = VectorXd::Zero(n);
  // Constraints on x gathered from solved levels.
  std::vector<VectorXd> eq_rows, in_rows;
  std::vector<double> eq_val, in_lo;
  auto level = [&](const solver::Level* lv, double mu2) -> bool {
    std::vector<Index> eqs, ins;
    if (lv != nullptr)
      for (Index i = 0; i < lv->rows(); ++i) {
        const double l = lv->lower(i), u = lv->upper(i);
        if (l == -solver::kInf && u == solver::kInf) continue;
        (l == u ? eqs : ins).push_back(i);
      }
    const Index mi = static_cast<Index>(ins.size());
    const Index nz = n + mi;
    MatrixXd H = MatrixXd::Zero(nz, nz);
    VectorXd g = VectorXd::Zero(nz);
    for (Index i : eqs) {
      const VectorXd a = lv->row(i);
      H.topLeftCorner(n, n) += a * a.transpose();
      g.head(n) -= lv->lower(i) * a;
    }
    H.topLeftCorner(n, n).diagonal().array() += mu2 + delta;
    if (mi > 0) H.bottomRightCorner(mi, mi).setIdentity();
    std::vector<VectorXd> crow;
    std::vector<double> cval;
    for (std::size_t k = 0; k < in_rows.size(); ++k) {
      VectorXd rr = VectorXd::Zero(nz);
      rr.head(n) = in_rows[k];
      crow.push_back(rr);
      cval.push_back(in_lo[k]);
    }
    for (Index j = 0; j < mi; ++j) {
      const Index i = ins[static_cast<std::size_t>(j)];
      VectorXd rr = VectorXd::Zero(nz);
      rr.head(n) = lv->row(i);
      rr[n + j] = -1.0;
      if (lv->upper(i) < solver::kInf) {  // −a x + w ≥ −u
        crow.push_back(-rr);
        cval.push_back(-lv->upper(i));
      }
      if (lv->lower(i) > -solver::kInf) {  // a x − w ≥ l
        crow.push_back(rr);
        cval.push_back(lv->lower(i));
      }
    }
    MatrixXd E(static_cast<Index>(eq_rows.size()), nz), C(static_cast<Index>(crow.size()), nz);
    VectorXd e(E.rows()), c(C.rows());
    for (Index k = 0; k < E.rows(); ++k) {
      E.row(k).setZero();
      E.row(k).head(n) = eq_rows[static_cast<std::size_t>(k)].transpose();
      e[k] = eq_val[static_cast<std::size_t>(k)];
    }
    for (Index k = 0; k < C.rows(); ++k) {
      C.row(k) = crow[static_cast<std::size_t>(k)].transpose();
      c[k] = cval[static_cast<std::size_t>(k)];
    }
    VectorXd z;
    if (!solveDenseQp(H, g, E, e, C, c, z)) return false;
    out.x = z.head(n);
    if (lv == nullptr) return true;
    // Hold this level's rows in the band reached.
    double ss = 0.0;
    for (Index i = 0; i < lv->rows(); ++i) {
      const double l = lv->lower(i), u = lv->upper(i);
      if (l == -solver::kInf && u == solver::kInf) continue;
      const VectorXd a = lv->row(i);
      const double v = a.dot(out.x);
      const double w = rowViolation(v, l, u);
      ss += w * w;
      const double tol = 1e-9 * std::max(1.0, a.norm()) * std::max(1.0, std::abs(v));
      if (l == u || std::abs(w) > tol) {
        eq_rows.push_back(a);
        eq_val.push_back(v);
      } else {
        if (u < solver::kInf) {
          in_rows.push_back(-a);
          in_lo.push_back(-std::max(u, v));
        }
        if (l > -solver::kInf) {
          in_rows.push_back(a);
          in_lo.push_back(std::min(l, v));
        }
      }
    }
    out.residual_norm.push_back(std::sqrt(ss));
    return true;
  };
  for (const solver::Level& lv : prob.levels) {
    const double mu = std::isfinite(lv.damping) && lv.damping > 0.0 ? std::min(lv.damping, 1e8) : 0.0;
    if (!level(&lv, mu * mu)) {
      out.failed_level = static_cast<int>(out.residual_norm.size());
      return out;
    }
  }
  out.ok = level(nullptr, 1.0);  // tie-break: min ||x||
  if (!out.ok) out.failed_level = static_cast<int>(prob.levels.size());
  return out;
}

}  // namespace capstack::reference
