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

// V4n: one AVX register (the AVX2 set). V4p: a pair of SSE2 registers (the baseline set;
// GCC's lowering of a 32-byte vector type without AVX goes through memory).
typedef double V4n __attribute__((vector_size(32)));
typedef double V2 __attribute__((vector_size(16)));
struct V4p {
  V2 a, b;
};
CAPSTACK_INLINE V4p operator+(V4p x, V4p y) { return {x.a + y.a, x.b + y.b}; }
CAPSTACK_INLINE V4p operator-(V4p x, V4p y) { return {x.a - y.a, x.b - y.b}; }
CAPSTACK_INLINE V4p operator*(V4p x, V4p y) { return {x.a * y.a, x.b * y.b}; }
CAPSTACK_INLINE V4p operator/(V4p x, V4p y) { return {x.a / y.a, x.b / y.b}; }
CAPSTACK_INLINE V4p& operator+=(V4p& x, V4p y) { return x = x + y; }

template <class V>
CAPSTACK_INLINE V ld(const double* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V>
CAPSTACK_INLINE void store(double* p, V v) {
  std::memcpy(p, &v, sizeof v);
}
template <class V>
CAPSTACK_INLINE V splat(double s) {
  const double a[4] = {s, s, s, s};
  return ld<V>(a);
}
template <class V>
CAPSTACK_INLINE V zero() {
  return splat<V>(0.0);
}
CAPSTACK_INLINE double hsum(V4n s) { return (s[0] + s[2]) + (s[1] + s[3]); }
CAPSTACK_INLINE double hsum(V4p s) {
  const V2 t = s.a + s.b;
  return t[0] + t[1];
}
// The four horizontal sums at once.
CAPSTACK_INLINE void hsum4(V4n s0, V4n s1, V4n s2, V4n s3, double* d) {
  const V4n u0 = __builtin_shufflevector(s0, s1, 0, 1, 4, 5) + __builtin_shufflevector(s0, s1, 2, 3, 6, 7);
  const V4n u1 = __builtin_shufflevector(s2, s3, 0, 1, 4, 5) + __builtin_shufflevector(s2, s3, 2, 3, 6, 7);
  store(d, __builtin_shufflevector(u0, u1, 0, 2, 4, 6) + __builtin_shufflevector(u0, u1, 1, 3, 5, 7));
}
CAPSTACK_INLINE void hsum4(V4p s0, V4p s1, V4p s2, V4p s3, double* d) {
  const V2 t0 = s0.a + s0.b, t1 = s1.a + s1.b, t2 = s2.a + s2.b, t3 = s3.a + s3.b;
  store(d, __builtin_shufflevector(t0, t1, 0, 2) + __builtin_shufflevector(t0, t1, 1, 3));
  store(d + 2, __builtin_shufflevector(t2, t3, 0, 2) + __builtin_shufflevector(t2, t3, 1, 3));
}

// Lanes kept by the last, overlapping chunk of a length that is not a multiple of four: the
// chunk [n−4, n) is loaded whole and the lanes already done are masked to zero.
alignas(32) constexpr double kTailMask[4][4] = {
    {0.0, 0.0, 0.0, 0.0}, {0.0, 0.0, 0.0, 1.0}, {0.0, 0.0, 1.0, 1.0}, {0.0, 1.0, 1.0, 1.0}};


template <class V>
CAPSTACK_INLINE double dotK(const double* a, const double* b, Index n) {
  if (n < 4) {
    double s = 0.0;
    for (Index i = 0; i < n; ++i) s += a[i] * b[i];
    return s;
  }
  V s0 = zero<V>();
  V s1 = s0;
  Index i = 0;
  for (; i + 8 <= n; i += 8) {
    s0 += ld<V>(a + i) * ld<V>(b + i);
    s1 += ld<V>(a + i + 4) * ld<V>(b + i + 4);
  }
  if (i + 4 <= n) {
    s0 += ld<V>(a + i) * ld<V>(b + i);
    i += 4;
  }
  if (i < n) s1 += ld<V>(a + n - 4) * ld<V>(b + n - 4) * ld<V>(kTailMask[n - i]);
  return hsum(s0 + s1);
}

// y += s·x
template <class V>
CAPSTACK_INLINE void axpyK(double* y, double s, const double* x, Index n) {
  if (n < 4) {
    for (Index i = 0; i < n; ++i) y[i] += s * x[i];
    return;
  }
  const V sv = splat<V>(s);
  Index i = 0;
  for (; i + 4 <= n; i += 4) store(y + i, ld<V>(y + i) + sv * ld<V>(x + i));
  if (i < n) store(y + n - 4, ld<V>(y + n - 4) + sv * ld<V>(x + n - 4) * ld<V>(kTailMask[n - i]));
}

// Reflector j of a QR (vector v = [1; QR(j+1.., j)], factor t) applied to y (rows j.. of a
// column).
template <class V>
CAPSTACK_INLINE void reflectK(const double* v, double t, double* y, Index len) {
  const double s = t * (y[0] + dotK<V>(v + 1, y + 1, len - 1));
  y[0] -= s;
  axpyK<V>(y + 1, -s, v + 1, len - 1);
}

// The same reflector applied to four columns at once (v loaded once per chunk, four
// independent sums).
template <class V>
CAPSTACK_INLINE void reflect4K(const double* v, double t, double* y0, double* y1, double* y2, double* y3,
                               Index len) {
  const double* v1 = v + 1;
  const Index n = len - 1;
  double d0, d1, d2, d3;
  if (n < 4) {
    d0 = d1 = d2 = d3 = 0.0;
    for (Index i = 1; i <= n; ++i) {
      d0 += v[i] * y0[i];
      d1 += v[i] * y1[i];
      d2 += v[i] * y2[i];
      d3 += v[i] * y3[i];
    }
  } else {
    V s0 = zero<V>();
    V s1 = s0, s2 = s0, s3 = s0;
    Index i = 0;
    for (; i + 4 <= n; i += 4) {
      const V vv = ld<V>(v1 + i);
      s0 += vv * ld<V>(y0 + 1 + i);
      s1 += vv * ld<V>(y1 + 1 + i);
      s2 += vv * ld<V>(y2 + 1 + i);
      s3 += vv * ld<V>(y3 + 1 + i);
    }
    if (i < n) {
      const V vt = ld<V>(v1 + n - 4) * ld<V>(kTailMask[n - i]);
      s0 += vt * ld<V>(y0 + 1 + n - 4);
      s1 += vt * ld<V>(y1 + 1 + n - 4);
      s2 += vt * ld<V>(y2 + 1 + n - 4);
      s3 += vt * ld<V>(y3 + 1 + n - 4);
    }
    double d[4];
    hsum4(s0, s1, s2, s3, d);
    d0 = d[0];
    d1 = d[1];
    d2 = d[2];
    d3 = d[3];
  }
  const double a0 = t * (y0[0] + d0), a1 = t * (y1[0] + d1), a2 = t * (y2[0] + d2), a3 = t * (y3[0] + d3);
  y0[0] -= a0;
  y1[0] -= a1;
  y2[0] -= a2;
  y3[0] -= a3;
  if (n < 4) {
    for (Index i = 1; i <= n; ++i) {
      y0[i] -= a0 * v[i];
      y1[i] -= a1 * v[i];
      y2[i] -= a2 * v[i];
      y3[i] -= a3 * v[i];
    }
    return;
  }
  const V b0 = splat<V>(a0), b1 = {a1, a1, a1, a1}, b2 = {a2, a2, a2, a2}, b3 = {a3, a3, a3, a3};
  Index i = 0;
  for (; i + 4 <= n; i += 4) {
    const V vv = ld<V>(v1 + i);
    store(y0 + 1 + i, ld<V>(y0 + 1 + i) - b0 * vv);
    store(y1 + 1 + i, ld<V>(y1 + 1 + i) - b1 * vv);
    store(y2 + 1 + i, ld<V>(y2 + 1 + i) - b2 * vv);
    store(y3 + 1 + i, ld<V>(y3 + 1 + i) - b3 * vv);
  }
  if (i < n) {
    const Index o = 1 + n - 4;
    const V vt = ld<V>(v1 + n - 4) * ld<V>(kTailMask[n - i]);
    store(y0 + o, ld<V>(y0 + o) - b0 * vt);
    store(y1 + o, ld<V>(y1 + o) - b1 * vt);
    store(y2 + o, ld<V>(y2 + o) - b2 * vt);
    store(y3 + o, ld<V>(y3 + o) - b3 * vt);
  }
}

// The same for M (2 or 3) columns whose stride is ld: the tail of a block of columns that is
// not a multiple of four.
template <class V, int M>
CAPSTACK_INLINE void reflectMK(const double* v, double t, double* y, Index stride, Index len) {
  const double* v1 = v + 1;
  const Index n = len - 1;
  double a[M];
  if (n < 4) {
    for (int c = 0; c < M; ++c) {
      double* yc = y + c * stride;
      double d = 0.0;
      for (Index i = 1; i <= n; ++i) d += v[i] * yc[i];
      a[c] = t * (yc[0] + d);
      yc[0] -= a[c];
      for (Index i = 1; i <= n; ++i) yc[i] -= a[c] * v[i];
    }
    return;
  }
  V s[M];
  for (int c = 0; c < M; ++c) s[c] = zero<V>();
  Index i = 0;
  for (; i + 4 <= n; i += 4) {
    const V vv = ld<V>(v1 + i);
    for (int c = 0; c < M; ++c) s[c] += vv * ld<V>(y + c * stride + 1 + i);
  }
  const Index o = 1 + n - 4;
  V vt = zero<V>();
  if (i < n) {
    vt = ld<V>(v1 + n - 4) * ld<V>(kTailMask[n - i]);
    for (int c = 0; c < M; ++c) s[c] += vt * ld<V>(y + c * stride + o);
  }
  for (int c = 0; c < M; ++c) {
    a[c] = t * (y[c * stride] + hsum(s[c]));
    y[c * stride] -= a[c];
  }
  V b[M];
  for (int c = 0; c < M; ++c) b[c] = splat<V>(a[c]);
  for (i = 0; i + 4 <= n; i += 4) {
    const V vv = ld<V>(v1 + i);
    for (int c = 0; c < M; ++c) store(y + c * stride + 1 + i, ld<V>(y + c * stride + 1 + i) - b[c] * vv);
  }
  if (i < n)
    for (int c = 0; c < M; ++c) store(y + c * stride + o, ld<V>(y + c * stride + o) - b[c] * vt);
}

// Reflector applied to cols columns of stride `stride` (four at a time, then the rest together).
template <class V>
CAPSTACK_INLINE void reflectColumnsK(const double* v, double t, double* y, Index stride, Index cols, Index len) {
  Index c = 0;
  for (; c + 4 <= cols; c += 4) {
    double* yc = y + c * stride;
    reflect4K<V>(v, t, yc, yc + stride, yc + 2 * stride, yc + 3 * stride, len);
  }
  switch (cols - c) {
    case 3: reflectMK<V, 3>(v, t, y + c * stride, stride, len); break;
    case 2: reflectMK<V, 2>(v, t, y + c * stride, stride, len); break;
    case 1: reflectK<V>(v, t, y + c * stride, len); break;
    default: break;
  }
}

template <class V>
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
    for (Index c = 0; c < k; ++c) exact[c] = norms[c] = dotK<V>(A + c * lda, A + c * lda, m);
  }
  // The pivot of the next step: the first column of largest remaining norm (found while the
  // norms are downdated).
  Index p = 0;
  double best = -1.0;
  if (pivot) {
    for (Index c = 0; c < k; ++c) {
      if (norms[c] > best) {
        best = norms[c];
        p = c;
      }
    }
  }
  Index rank = 0;
  for (Index j = 0; j < steps; ++j) {
    const Index len = m - j;
    if (pivot) {
      if (best <= tol2) break;
      if (p != j) {
        double* a = A + j * lda;
        double* b = A + p * lda;
        Index i = 0;
        for (; i + 4 <= m; i += 4) {
          const V t0 = ld<V>(a + i);
          store(a + i, ld<V>(b + i));
          store(b + i, t0);
        }
        for (; i < m; ++i) std::swap(a[i], b[i]);
        std::swap(perm[j], perm[p]);
        std::swap(norms[j], norms[p]);
        std::swap(exact[j], exact[p]);
      }
    }
    double* x = A + j * lda + j;
    const double normx = std::sqrt(x[0] * x[0] + dotK<V>(x + 1, x + 1, len - 1));
    if (normx <= tol || normx == 0.0) break;
    const double alpha = x[0];
    const double beta = alpha >= 0.0 ? -normx : normx;
    const double t = (beta - alpha) / beta;
    tau[j] = t;
    const double d = alpha - beta;
    {
      const V dv = splat<V>(d);
      Index i = 1;
      for (; i + 4 <= len; i += 4) store(x + i, ld<V>(x + i) / dv);
      for (; i < len; ++i) x[i] /= d;
    }
    x[0] = beta;
    reflectColumnsK<V>(x, t, A + (j + 1) * lda + j, lda, kt - j - 1, len);
    if (pivot) {
      best = -1.0;
      p = j + 1;
      for (Index c = j + 1; c < k; ++c) {
        const double* y = A + c * lda + j;
        double nc = norms[c] - y[0] * y[0];
        if (nc <= 1e-4 * exact[c]) exact[c] = nc = dotK<V>(y + 1, y + 1, len - 1);
        norms[c] = nc;
        if (nc > best) {
          best = nc;
          p = c;
        }
      }
    }
    rank = j + 1;
  }
  return rank;
}

template <class V>
CAPSTACK_INLINE void applyQtK(const double* QR, Index ld, Index m, const double* tau, Index count, double* B,
                              Index ldb, Index cols) {
  for (Index c = 0; c < cols; ++c) {
    double* b = B + c * ldb;
    for (Index j = 0; j < count; ++j) reflectK<V>(QR + j * ld + j, tau[j], b + j, m - j);
  }
}

template <class V>
CAPSTACK_INLINE void applyQK(const double* QR, Index ld, Index m, const double* tau, Index count, double* B,
                             Index ldb, Index cols) {
  // Reflector by reflector, each over every column (blocks of four, then the rest together): the
  // blocks are independent, so their dot products overlap.
  for (Index j = count - 1; j >= 0; --j) reflectColumnsK<V>(QR + j * ld + j, tau[j], B + j, ldb, cols, m - j);
}

template <class V>
CAPSTACK_INLINE void multiplyK(const double* M, Index ld, Index rows, Index cols, const double* q, double* out) {
  std::fill(out, out + rows, 0.0);
  for (Index j = 0; j < cols; ++j) axpyK<V>(out, q[j], M + j * ld, rows);
}

// Four dot products a_r·y of length n ≥ 4: y is loaded once per chunk, the four sums are
// independent, and a length that is not a multiple of four ends with one overlapping masked chunk.
template <class V>
CAPSTACK_INLINE void dot4K(const double* a0, const double* a1, const double* a2, const double* a3, const double* y,
                           Index n, double* out) {
  V s0 = zero<V>();
  V s1 = s0, s2 = s0, s3 = s0;
  Index i = 0;
  for (; i + 4 <= n; i += 4) {
    const V yv = ld<V>(y + i);
    s0 += ld<V>(a0 + i) * yv;
    s1 += ld<V>(a1 + i) * yv;
    s2 += ld<V>(a2 + i) * yv;
    s3 += ld<V>(a3 + i) * yv;
  }
  if (i < n) {
    const Index o = n - 4;
    const V yt = ld<V>(y + o) * ld<V>(kTailMask[n - i]);
    s0 += ld<V>(a0 + o) * yt;
    s1 += ld<V>(a1 + o) * yt;
    s2 += ld<V>(a2 + o) * yt;
    s3 += ld<V>(a3 + o) * yt;
  }
  hsum4(s0, s1, s2, s3, out);
}

// Four rows at a time (dot4K); rows shorter than four one by one.
template <class V>
CAPSTACK_INLINE void dotRowsK(const double* const* rows, Index count, const double* y, Index n, double* out) {
  Index r = 0;
  if (n >= 4)
    for (; r + 4 <= count; r += 4) dot4K<V>(rows[r], rows[r + 1], rows[r + 2], rows[r + 3], y, n, out + r);
  for (; r < count; ++r) out[r] = dotK<V>(rows[r], y, n);
}

// out = Mᵀ c: the columns of M are contiguous, four per pass as in dotRowsK.
template <class V>
CAPSTACK_INLINE void multiplyTransposedK(const double* M, Index ld, Index rows, Index cols, const double* c,
                                         double* out) {
  Index j = 0;
  if (rows >= 4)
    for (; j + 4 <= cols; j += 4) {
      const double* a = M + j * ld;
      dot4K<V>(a, a + ld, a + 2 * ld, a + 3 * ld, c, rows, out + j);
    }
  for (; j < cols; ++j) out[j] = dotK<V>(M + j * ld, c, rows);
}

// out = Σ c[r]·rows[r], four rows per pass (out loaded and stored once per chunk).
template <class V>
CAPSTACK_INLINE void combineRowsK(const double* const* rows, const double* c, Index count, Index n, double* out) {
  std::fill(out, out + n, 0.0);
  Index r = 0;
  for (; r + 4 <= count; r += 4) {
    const double* a0 = rows[r];
    const double* a1 = rows[r + 1];
    const double* a2 = rows[r + 2];
    const double* a3 = rows[r + 3];
    const double c0 = c[r], c1 = c[r + 1], c2 = c[r + 2], c3 = c[r + 3];
    const V b0 = splat<V>(c0), b1 = splat<V>(c1), b2 = splat<V>(c2), b3 = splat<V>(c3);
    Index i = 0;
    for (; i + 4 <= n; i += 4)
      store(out + i, ld<V>(out + i) + b0 * ld<V>(a0 + i) + b1 * ld<V>(a1 + i) + b2 * ld<V>(a2 + i) +
                         b3 * ld<V>(a3 + i));
    for (; i < n; ++i) out[i] += c0 * a0[i] + c1 * a1[i] + c2 * a2[i] + c3 * a3[i];
  }
  for (; r < count; ++r) axpyK<V>(out, c[r], rows[r], n);
}

template <class V>
CAPSTACK_INLINE void squaredNormsK(const double* const* rows, Index count, Index n, double* out) {
  for (Index r = 0; r < count; ++r) out[r] = dotK<V>(rows[r], rows[r], n);
}

struct Kernels {
  Index (*qr)(double*, Index, Index, Index, Index, double*, Index*, double*, double, bool);
  void (*applyQt)(const double*, Index, Index, const double*, Index, double*, Index, Index);
  void (*applyQ)(const double*, Index, Index, const double*, Index, double*, Index, Index);
  void (*multiplyTransposed)(const double*, Index, Index, Index, const double*, double*);
  void (*multiply)(const double*, Index, Index, Index, const double*, double*);
  void (*dotRows)(const double* const*, Index, const double*, Index, double*);
  void (*combineRows)(const double* const*, const double*, Index, Index, double*);
  void (*squaredNorms)(const double* const*, Index, Index, double*);
};

#define CAPSTACK_KERNEL_SET(NS, ATTR, VT)                                                                        \
  namespace NS {                                                                                             \
  ATTR Index qr(double* A, Index lda, Index m, Index k, Index carried, double* tau, Index* perm,              \
                double* norms, double tol, bool pivot) {                                                      \
    return qrK<VT>(A, lda, m, k, carried, tau, perm, norms, tol, pivot);                                         \
  }                                                                                                          \
  ATTR void applyQt(const double* QR, Index ld, Index m, const double* tau, Index count, double* B, Index ldb, \
                    Index cols) {                                                                            \
    applyQtK<VT>(QR, ld, m, tau, count, B, ldb, cols);                                                           \
  }                                                                                                          \
  ATTR void applyQ(const double* QR, Index ld, Index m, const double* tau, Index count, double* B, Index ldb,  \
                   Index cols) {                                                                             \
    applyQK<VT>(QR, ld, m, tau, count, B, ldb, cols);                                                            \
  }                                                                                                          \
  ATTR void multiplyTransposed(const double* M, Index ld, Index rows, Index cols, const double* c,            \
                               double* out) {                                                                \
    multiplyTransposedK<VT>(M, ld, rows, cols, c, out);                                                          \
  }                                                                                                          \
  ATTR void multiply(const double* M, Index ld, Index rows, Index cols, const double* q, double* out) {      \
    multiplyK<VT>(M, ld, rows, cols, q, out);                                                                    \
  }                                                                                                          \
  ATTR void dotRows(const double* const* rows, Index count, const double* y, Index n, double* out) {         \
    dotRowsK<VT>(rows, count, y, n, out);                                                                        \
  }                                                                                                          \
  ATTR void combineRows(const double* const* rows, const double* c, Index count, Index n, double* out) {     \
    combineRowsK<VT>(rows, c, count, n, out);                                                                    \
  }                                                                                                          \
  ATTR void squaredNorms(const double* const* rows, Index count, Index n, double* out) {                     \
    squaredNormsK<VT>(rows, count, n, out);                                                                      \
  }                                                                                                          \
  constexpr Kernels kSet{qr, applyQt, applyQ, multiplyTransposed, multiply, dotRows, combineRows, squaredNorms}; \
  }

CAPSTACK_KERNEL_SET(baseline, , V4p)
#if defined(__x86_64__) && defined(__GNUC__)
#define CAPSTACK_HAVE_AVX2_KERNELS 1
CAPSTACK_KERNEL_SET(avx2, __attribute__((target("avx2,fma"))), V4n)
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

void dotRows(const double* const* rows, Index count, const double* y, Index n, double* out) {
  if (count > 0) K().dotRows(rows, count, y, n, out);
}

void combineRows(const double* const* rows, const double* c, Index count, Index n, double* out) {
  K().combineRows(rows, c, count, n, out);
}

void squaredNorms(const double* const* rows, Index count, Index n, double* out) {
  if (count > 0) K().squaredNorms(rows, count, n, out);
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
