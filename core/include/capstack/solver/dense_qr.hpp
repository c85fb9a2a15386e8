#pragma once
// Allocation-free dense Householder kernels used by the HQP solver. All operate in place on
// caller-owned column-major storage (blocks of preallocated matrices); none allocates or throws.
//
// The loops are written on raw columns (contiguous) with short vector types and compiled twice:
// for the x86-64 baseline (SSE2) and for AVX2+FMA. The AVX2 set is picked at load time where the
// CPU has it; selectKernels() switches explicitly (tests run both).

#include <Eigen/Core>

namespace capstack::solver::dense {

using Eigen::Index;

enum class KernelIsa : unsigned char { Baseline, Avx2 };

// The instruction set the kernels use now.
KernelIsa activeKernels() noexcept;
// Use `isa` if the CPU supports it (returns whether it is now active). Process-wide; not meant
// to be switched while another thread solves.
bool selectKernels(KernelIsa isa) noexcept;

// Householder QR of the m×k block A with optional column pivoting: A·P = Q·R.
// On return the upper triangle holds R, the strictly lower part of the first `rank` columns holds
// the Householder vectors (unit leading entry implicit), tau[0..rank) their factors, and perm[j]
// the original index of the column now at position j. With pivoting the factorisation stops
// when the largest remaining column norm is ≤ tol; without, when a pivot column is ≤ tol.
// The last `carried` columns of A are not factored (k = A.cols() − carried) and never pivoted,
// but every reflector is applied to them: on return they hold Qᵀ times their input (the first
// `rank` reflectors).
// Requires tau, perm of length ≥ k and norms of length ≥ 2k. Returns the numerical rank.
Index qr(Eigen::Ref<Eigen::MatrixXd> A, double* tau, Index* perm, double* norms, double tol, bool pivot,
         Index carried = 0);

// b ← Qᵀ b and b ← Q b using the first `count` reflectors of a qr() result (b has A.rows()).
void applyQt(const Eigen::Ref<const Eigen::MatrixXd>& QR, const double* tau, Index count,
             Eigen::Ref<Eigen::VectorXd> b);
void applyQ(const Eigen::Ref<const Eigen::MatrixXd>& QR, const double* tau, Index count,
            Eigen::Ref<Eigen::VectorXd> b);
// The same on every column of B (B has QR.rows() rows).
void applyQColumns(const Eigen::Ref<const Eigen::MatrixXd>& QR, const double* tau, Index count,
                   Eigen::Ref<Eigen::MatrixXd> B);

// Solve R y = b (back substitution) or Rᵀ y = b (forward) with R the leading n×n upper
// triangle of QR; y overwrites b (length ≥ n).
void solveUpper(const Eigen::Ref<const Eigen::MatrixXd>& QR, Index n, Eigen::Ref<Eigen::VectorXd> b);
void solveUpperTransposed(const Eigen::Ref<const Eigen::MatrixXd>& QR, Index n, Eigen::Ref<Eigen::VectorXd> b);

// out = Mᵀ c (out has M.cols() entries) and out = M q (out has M.rows() entries).
void multiplyTransposed(const Eigen::Ref<const Eigen::MatrixXd>& M, const double* c, double* out);
void multiply(const Eigen::Ref<const Eigen::MatrixXd>& M, const double* q, double* out);

// out[i] = rows[i]·y for count rows of length n (each row contiguous).
void dotRows(const double* const* rows, Index count, const double* y, Index n, double* out);

// out = Σ c[i]·rows[i] over count rows of length n (out has n entries; 0 when count = 0).
void combineRows(const double* const* rows, const double* c, Index count, Index n, double* out);

// out[i] = ||rows[i]||² for count rows of length n (NaN or +inf for non-finite entries).
void squaredNorms(const double* const* rows, Index count, Index n, double* out);

// Workspace for minNormLeastSquares, sized for up to max_rows × max_cols.
struct LsqWorkspace {
  void resize(Index max_rows, Index max_cols);
  Eigen::MatrixXd T;
  Eigen::VectorXd tau, tau2, norms, y;
  Eigen::Matrix<Index, Eigen::Dynamic, 1> perm, perm2;
};

// Minimum-norm minimiser v of ||B v − c||₂ via a complete orthogonal decomposition (rank by
// column-pivoted QR with threshold tol). B (m×s) and c (m) are overwritten; v has length s.
// Returns the numerical rank of B.
Index minNormLeastSquares(Eigen::Ref<Eigen::MatrixXd> B, Eigen::Ref<Eigen::VectorXd> c, double tol,
                          LsqWorkspace& ws, Eigen::Ref<Eigen::VectorXd> v);

}  // namespace capstack::solver::dense
