#include "capstack/solver/dense_qr.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace capstack::solver::dense {

Index qr(Eigen::Ref<Eigen::MatrixXd> A, double* tau, Index* perm, double* norms, double tol, bool pivot) {
  const Index m = A.rows();
  const Index k = A.cols();
  for (Index j = 0; j < k; ++j) perm[j] = j;
  const Index steps = std::min(m, k);
  const double tol2 = tol * tol;
  // Squared partial column norms, downdated after every step and recomputed when cancellation
  // has eaten most of them (as LAPACK's xGEQP3 does). norms[k..2k) keeps the last exact value.
  double* exact = norms + k;
  if (pivot) {
    for (Index c = 0; c < k; ++c) exact[c] = norms[c] = A.col(c).squaredNorm();
  }
  Index rank = 0;
  for (Index j = 0; j < steps; ++j) {
    const Index len = m - j;
    if (pivot) {
      Index p = j;
      double best = -1.0;
      for (Index c = j; c < k; ++c) {
        if (norms[c] > best) {
          best = norms[c];
          p = c;
        }
      }
      if (best <= tol2) break;
      if (p != j) {
        A.col(j).swap(A.col(p));
        std::swap(perm[j], perm[p]);
        std::swap(norms[j], norms[p]);
        std::swap(exact[j], exact[p]);
      }
    }
    auto x = A.col(j).segment(j, len);
    const double normx = x.norm();
    if (normx <= tol || normx == 0.0) break;
    const double alpha = x(0);
    const double beta = alpha >= 0.0 ? -normx : normx;
    tau[j] = (beta - alpha) / beta;
    x.tail(len - 1) /= (alpha - beta);
    x(0) = beta;
    for (Index c = j + 1; c < k; ++c) {
      auto y = A.col(c).segment(j, len);
      const double s = tau[j] * (y(0) + x.tail(len - 1).dot(y.tail(len - 1)));
      y(0) -= s;
      y.tail(len - 1) -= s * x.tail(len - 1);
      if (pivot) {
        norms[c] -= y(0) * y(0);
        if (norms[c] <= 1e-4 * exact[c]) exact[c] = norms[c] = y.tail(len - 1).squaredNorm();
      }
    }
    rank = j + 1;
  }
  return rank;
}

namespace {
inline void reflect(const Eigen::Ref<const Eigen::MatrixXd>& QR, const double* tau, Index j,
                    Eigen::Ref<Eigen::VectorXd>& b) {
  const Index len = QR.rows() - j - 1;
  const auto v = QR.col(j).segment(j + 1, len);
  const double s = tau[j] * (b(j) + v.dot(b.segment(j + 1, len)));
  b(j) -= s;
  b.segment(j + 1, len) -= s * v;
}
}  // namespace

void applyQt(const Eigen::Ref<const Eigen::MatrixXd>& QR, const double* tau, Index count,
             Eigen::Ref<Eigen::VectorXd> b) {
  for (Index j = 0; j < count; ++j) reflect(QR, tau, j, b);
}

void applyQ(const Eigen::Ref<const Eigen::MatrixXd>& QR, const double* tau, Index count,
            Eigen::Ref<Eigen::VectorXd> b) {
  for (Index j = count - 1; j >= 0; --j) reflect(QR, tau, j, b);
}

void solveUpper(const Eigen::Ref<const Eigen::MatrixXd>& QR, Index n, Eigen::Ref<Eigen::VectorXd> b) {
  for (Index i = n - 1; i >= 0; --i) {
    b(i) /= QR(i, i);
    b.head(i) -= b(i) * QR.col(i).head(i);
  }
}

void solveUpperTransposed(const Eigen::Ref<const Eigen::MatrixXd>& QR, Index n, Eigen::Ref<Eigen::VectorXd> b) {
  for (Index i = 0; i < n; ++i) b(i) = (b(i) - QR.col(i).head(i).dot(b.head(i))) / QR(i, i);
}

void LsqWorkspace::resize(Index max_rows, Index max_cols) {
  T.resize(max_cols, max_cols);
  tau.resize(max_cols);
  tau2.resize(max_cols);
  norms.resize(2 * max_cols);
  y.resize(std::max(max_rows, max_cols));
  perm.resize(max_cols);
  perm2.resize(max_cols);
}

Index minNormLeastSquares(Eigen::Ref<Eigen::MatrixXd> B, Eigen::Ref<Eigen::VectorXd> c, double tol,
                          LsqWorkspace& ws, Eigen::Ref<Eigen::VectorXd> v) {
  const Index s = B.cols();
  v.setZero();
  const Index m = B.rows();
  if (s == 0 || m == 0) return 0;
  if (m < s) {
    // Wide: with full row rank the minimum-norm solution comes from one QR of Bᵀ,
    // Bᵀ P = Q R  ⇒  v = Q [R⁻ᵀ Pᵀ c; 0]. Rank-deficient wide blocks take the general path.
    auto T = ws.T.topLeftCorner(s, m);
    T = B.transpose();
    if (qr(T, ws.tau2.data(), ws.perm2.data(), ws.norms.data(), tol, true) == m) {
      auto y = ws.y.head(s);
      for (Index i = 0; i < m; ++i) y(i) = c(ws.perm2(i));
      y.tail(s - m).setZero();
      solveUpperTransposed(T, m, y);
      applyQ(T, ws.tau2.data(), m, y);
      v = y;
      return m;
    }
  }
  const Index rank = qr(B, ws.tau.data(), ws.perm.data(), ws.norms.data(), tol, true);
  if (rank == 0) return 0;
  applyQt(B, ws.tau.data(), rank, c);
  auto y = ws.y.head(s);
  if (rank == s) {
    y = c.head(s);
    solveUpper(B, s, y);
  } else {
    // [R11 R12] = [Lᵀ 0]·Vᵀ from the QR of its transpose; the min-norm y = V·[L⁻ᵀ d; 0].
    auto T = ws.T.topLeftCorner(s, rank);
    for (Index i = 0; i < rank; ++i) {
      T.col(i).head(i).setZero();
      for (Index j = i; j < s; ++j) T(j, i) = B(i, j);
    }
    qr(T, ws.tau2.data(), ws.perm2.data(), ws.norms.data(), 0.0, false);
    y.setZero();
    y.head(rank) = c.head(rank);
    solveUpperTransposed(T, rank, y);
    applyQ(T, ws.tau2.data(), rank, y);
  }
  for (Index j = 0; j < s; ++j) v(ws.perm(j)) = y(j);
  return rank;
}

}  // namespace capstack::solver::dense
