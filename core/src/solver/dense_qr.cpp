#include "capstack/solver/dense_qr.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>

namespace capstack::solver::dense {

namespace {

// ---------------------------------------------------------------------------------------------
// Raw column kernels. Every body is always inlined into the two entry sets below, so it is
// compiled once for the baseline and once for AVX2+FMA. Four-wide vectors: two SSE2 registers
// on the baseline, one AVX register otherwise. Loads and stores go through memcpy (unaligned,
// no aliasing questions).

#define CAPSTACK_INLINE [[gnu::always_inline]] inline

// The vector type never crosses a call boundary (everything is inlined), so the ABI note about
// passing 32-byte vectors without AVX does not apply.
#pragma GCC diagnostic ignored "-Wpsabi"

typedef double V4 __attribute__((vector_size(32)));

CAPSTACK_INLINE V4 load(const double* p) {
  V4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
CAPSTACK_INLINE void store(double* p, V4 v) { std::memcpy(p, &v, sizeof v); }

CAPSTACK_INLINE double dotK(const double* a, const double* b, Index n) {
  V4 s0 = {0.0, 0.0, 0.0, 0.0};
  V4 s1 = s0;
  Index i = 0;
  for (; i + 8 <= n; i += 8) {
    s0 += load(a + i) * load(b + i);
    s1 += load(a + i + 4) * load(b + i + 4);
  }
  if (i + 4 <= n) {
    s0 += load(a + i) * load(b + i);
    i += 4;
  }
  s0 += s1;
  double s = (s0[0] + s0[2]) + (s0[1] + s0[3]);
  for (; i < n; ++i) s += a[i] * b[i];
  return s;
}

// y += s·x
CAPSTACK_INLINE void axpyK(double* y, double s, const double* x, Index n) {
  const V4 sv = {s, s, s, s};
  Index i = 0;
  for (; i + 4 <= n; i += 4) store(y + i, load(y + i) + sv * load(x + i));
  for (; i < n; ++i) y[i] += s * x[i];
}

// Reflector j of a QR (vector v = [1; QR(j+1.., j)], factor t) applied to y (rows j.. of a
// column).
CAPSTACK_INLINE void reflectK(const double* v, double t, double* y, Index len) {
  const double s = t * (y[0] + dotK(v + 1, y + 1, len - 1));
  y[0] -= s;
  axpyK(y + 1, -s, v + 1, len - 1);
}

CAPSTACK_INLINE Index qrK(double* A, Index lda, Index m, Index k, Index carried, double* tau, Index* perm,
                          double* norms, double tol, bool pivot) {
  for (Index j = 0; j < k; ++j) perm[j] = j;
  const Index steps = std::min(m, k);
  const Index kt = k + carried;
  const double tol2 = tol * tol;
  // Squared partial column norms, downdated after every step and recomputed when cancellation
  // has eaten most of them (as LAPACK's xGEQP3 does). norms[k..2k) keeps the last exact value.
  double* exact = norms + k;
  if (pivot) {
    for (Index c = 0; c < k; ++c) exact[c] = norms[c] = dotK(A + c * lda, A + c * lda, m);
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
        std::swap_ranges(A + j * lda, A + j * lda + m, A + p * lda);
        std::swap(perm[j], perm[p]);
        std::swap(norms[j], norms[p]);
        std::swap(exact[j], exact[p]);
      }
    }
    double* x = A + j * lda + j;
    const double normx = std::sqrt(x[0] * x[0] + dotK(x + 1, x + 1, len - 1));
    if (normx <= tol || normx == 0.0) break;
    const double alpha = x[0];
    const double beta = alpha >= 0.0 ? -normx : normx;
    const double t = (beta - alpha) / beta;
    tau[j] = t;
    const double d = alpha - beta;
    for (Index i = 1; i < len; ++i) x[i] /= d;
    x[0] = beta;
    for (Index c = j + 1; c < kt; ++c) {
      double* y = A + c * lda + j;
      reflectK(x, t, y, len);
      if (pivot && c < k) {
        norms[c] -= y[0] * y[0];
        if (norms[c] <= 1e-4 * exact[c]) exact[c] = norms[c] = dotK(y + 1, y + 1, len - 1);
      }
    }
    rank = j + 1;
  }
  return rank;
}

CAPSTACK_INLINE void applyQtK(const double* QR, Index ld, Index m, const double* tau, Index count, double* B,
                              Index ldb, Index cols) {
  for (Index c = 0; c < cols; ++c) {
    double* b = B + c * ldb;
    for (Index j = 0; j < count; ++j) reflectK(QR + j * ld + j, tau[j], b + j, m - j);
  }
}

CAPSTACK_INLINE void applyQK(const double* QR, Index ld, Index m, const double* tau, Index count, double* B,
                             Index ldb, Index cols) {
  for (Index c = 0; c < cols; ++c) {
    double* b = B + c * ldb;
    for (Index j = count - 1; j >= 0; --j) reflectK(QR + j * ld + j, tau[j], b + j, m - j);
  }
}

CAPSTACK_INLINE void multiplyTransposedK(const double* M, Index ld, Index rows, Index cols, const double* c,
                                         double* out) {
  for (Index j = 0; j < cols; ++j) out[j] = dotK(M + j * ld, c, rows);
}

CAPSTACK_INLINE void multiplyK(const double* M, Index ld, Index rows, Index cols, const double* q, double* out) {
  std::fill(out, out + rows, 0.0);
  for (Index j = 0; j < cols; ++j) axpyK(out, q[j], M + j * ld, rows);
}

struct Kernels {
  Index (*qr)(double*, Index, Index, Index, Index, double*, Index*, double*, double, bool);
  void (*applyQt)(const double*, Index, Index, const double*, Index, double*, Index, Index);
  void (*applyQ)(const double*, Index, Index, const double*, Index, double*, Index, Index);
  void (*multiplyTransposed)(const double*, Index, Index, Index, const double*, double*);
  void (*multiply)(const double*, Index, Index, Index, const double*, double*);
};

#define CAPSTACK_KERNEL_SET(NS, ATTR)                                                                        \
  namespace NS {                                                                                             \
  ATTR Index qr(double* A, Index lda, Index m, Index k, Index carried, double* tau, Index* perm,              \
                double* norms, double tol, bool pivot) {                                                      \
    return qrK(A, lda, m, k, carried, tau, perm, norms, tol, pivot);                                         \
  }                                                                                                          \
  ATTR void applyQt(const double* QR, Index ld, Index m, const double* tau, Index count, double* B, Index ldb, \
                    Index cols) {                                                                            \
    applyQtK(QR, ld, m, tau, count, B, ldb, cols);                                                           \
  }                                                                                                          \
  ATTR void applyQ(const double* QR, Index ld, Index m, const double* tau, Index count, double* B, Index ldb,  \
                   Index cols) {                                                                             \
    applyQK(QR, ld, m, tau, count, B, ldb, cols);                                                            \
  }                                                                                                          \
  ATTR void multiplyTransposed(const double* M, Index ld, Index rows, Index cols, const double* c,            \
                               double* out) {                                                                \
    multiplyTransposedK(M, ld, rows, cols, c, out);                                                          \
  }                                                                                                          \
  ATTR void multiply(const double* M, Index ld, Index rows, Index cols, const double* q, double* out) {      \
    multiplyK(M, ld, rows, cols, q, out);                                                                    \
  }                                                                                                          \
  constexpr Kernels kSet{qr, applyQt, applyQ, multiplyTransposed, multiply};                                 \
  }

CAPSTACK_KERNEL_SET(baseline, )
#if defined(__x86_64__) && defined(__GNUC__)
#define CAPSTACK_HAVE_AVX2_KERNELS 1
CAPSTACK_KERNEL_SET(avx2, __attribute__((target("avx2,fma"))))
#else
#define CAPSTACK_HAVE_AVX2_KERNELS 0
#endif

bool cpuHasAvx2() noexcept {
#if CAPSTACK_HAVE_AVX2_KERNELS
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
  return false;
#endif
}

struct Active {
  Active() {
#if CAPSTACK_HAVE_AVX2_KERNELS
    if (cpuHasAvx2()) {
      set = &avx2::kSet;
      isa = KernelIsa::Avx2;
    }
#endif
  }
  const Kernels* set = &baseline::kSet;
  KernelIsa isa = KernelIsa::Baseline;
};

Active& active() {
  static Active a;
  return a;
}

inline const Kernels& K() { return *active().set; }

}  // namespace

KernelIsa activeKernels() noexcept { return active().isa; }

bool selectKernels(KernelIsa isa) noexcept {
  Active& a = active();
  if (isa == KernelIsa::Baseline) {
    a.set = &baseline::kSet;
    a.isa = isa;
    return true;
  }
#if CAPSTACK_HAVE_AVX2_KERNELS
  if (cpuHasAvx2()) {
    a.set = &avx2::kSet;
    a.isa = isa;
    return true;
  }
#endif
  return false;
}

Index qr(Eigen::Ref<Eigen::MatrixXd> A, double* tau, Index* perm, double* norms, double tol, bool pivot,
         Index carried) {
  return K().qr(A.data(), A.outerStride(), A.rows(), A.cols() - carried, carried, tau, perm, norms, tol, pivot);
}

void applyQt(const Eigen::Ref<const Eigen::MatrixXd>& QR, const double* tau, Index count,
             Eigen::Ref<Eigen::VectorXd> b) {
  K().applyQt(QR.data(), QR.outerStride(), QR.rows(), tau, count, b.data(), b.size(), 1);
}

void applyQ(const Eigen::Ref<const Eigen::MatrixXd>& QR, const double* tau, Index count,
            Eigen::Ref<Eigen::VectorXd> b) {
  K().applyQ(QR.data(), QR.outerStride(), QR.rows(), tau, count, b.data(), b.size(), 1);
}

void applyQColumns(const Eigen::Ref<const Eigen::MatrixXd>& QR, const double* tau, Index count,
                   Eigen::Ref<Eigen::MatrixXd> B) {
  K().applyQ(QR.data(), QR.outerStride(), QR.rows(), tau, count, B.data(), B.outerStride(), B.cols());
}

void multiplyTransposed(const Eigen::Ref<const Eigen::MatrixXd>& M, const double* c, double* out) {
  K().multiplyTransposed(M.data(), M.outerStride(), M.rows(), M.cols(), c, out);
}

void multiply(const Eigen::Ref<const Eigen::MatrixXd>& M, const double* q, double* out) {
  K().multiply(M.data(), M.outerStride(), M.rows(), M.cols(), q, out);
}

void solveUpper(const Eigen::Ref<const Eigen::MatrixXd>& QR, Index n, Eigen::Ref<Eigen::VectorXd> b) {
  const double* R = QR.data();
  const Index ld = QR.outerStride();
  double* y = b.data();
  for (Index i = n - 1; i >= 0; --i) {
    const double yi = y[i] / R[i * ld + i];
    y[i] = yi;
    const double* col = R + i * ld;
    for (Index j = 0; j < i; ++j) y[j] -= yi * col[j];
  }
}

void solveUpperTransposed(const Eigen::Ref<const Eigen::MatrixXd>& QR, Index n, Eigen::Ref<Eigen::VectorXd> b) {
  const double* R = QR.data();
  const Index ld = QR.outerStride();
  double* y = b.data();
  for (Index i = 0; i < n; ++i) {
    const double* col = R + i * ld;
    double s = y[i];
    for (Index j = 0; j < i; ++j) s -= col[j] * y[j];
    y[i] = s / col[i];
  }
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
