#pragma once
// Hierarchical least squares with inequalities at every level (a stack of tasks).
//
// Problem. Levels k = 0..L-1, highest priority first. Every row is  l ≤ a·x ≤ u  (an equality
// when l == u; ±infinity for one-sided rows). The violation of a row is dist(a·x, [l, u]) and
// level k's violation vector is w_k. The solution is lexicographically optimal: level k minimises
// ||w_k||² + μ_k²||x||² (μ_k = damping, 0 by default) over the set of x that keep every level
// above at its optimal violation. Remaining freedom is resolved by minimum ||x|| (an implicit
// last level "x = 0", run only when freedom is left), so x is unique and independent of the
// warm start.
//
// Algorithm (docs/solver.md). A nullspace cascade: level k works in an orthonormal basis Z of
// the nullspace of the rows frozen above it (equality rows, and inequality rows left violated),
// and solves its least-squares-with-inequalities problem by a primal active-set method: the
// level's own rows enter the least-squares objective while violated, inequality rows of upper
// levels that are still satisfiable are hard constraints. Iterates stay feasible, so a run out
// of iterations still returns a feasible, monotonically improved x. Each level starts from the
// previous solve's working set (warm start). All storage is sized by reserve(); solve() neither
// allocates nor throws.
//
// Damped levels (μ_k > 0) freeze their violated rows at the values reached, so lower levels
// keep the damped level's result exactly.

#include <Eigen/Core>

#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

namespace capstack::solver {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

enum class Status : std::uint8_t {
  Solved,         // every level solved to optimality
  RowsRejected,   // solved, but some rows were ignored as invalid (a NaN/Inf coefficient or row
                  // norm ≥ 1e100, a NaN bound, l > u, l = +inf or u = −inf; finite bounds beyond
                  // ±1e100 count as ±inf); see LevelResult::rejected_rows
  MaxIterations,  // iteration budget exhausted: x is feasible for the levels above the level
                  // being solved and improves that level; lower levels were not optimised
  InvalidInput,   // problem shape does not match the solver's reserve(); x = 0
  NumericalFailure,  // safety net, not expected: a non-finite iterate appeared; x = 0
};

const char* toString(Status s) noexcept;

// Rows of one priority level, with a fixed capacity. Filled by the caller every tick:
// clear(), then add rows. Adding never allocates.
class Level {
 public:
  Level() = default;
  Level(Eigen::Index n_vars, Eigen::Index capacity);

  void clear() noexcept { rows_ = 0; }
  // Each returns the row index, or -1 when the level is full (row not added).
  Eigen::Index addRow(const Eigen::Ref<const Eigen::RowVectorXd>& a, double lower, double upper) noexcept;
  Eigen::Index addEquality(const Eigen::Ref<const Eigen::RowVectorXd>& a, double b) noexcept {
    return addRow(a, b, b);
  }
  // The identity row e_var (a bound on one variable); the solver treats it cheaply.
  Eigen::Index addBound(Eigen::Index var, double lower, double upper) noexcept;

  Eigen::Index rows() const noexcept { return rows_; }
  Eigen::Index capacity() const noexcept { return At_.cols(); }
  Eigen::Index numVars() const noexcept { return At_.rows(); }
  // Row i (i < rows()) as a column vector of length numVars().
  auto row(Eigen::Index i) const noexcept { return At_.col(i); }
  double lower(Eigen::Index i) const noexcept { return l_[i]; }
  double upper(Eigen::Index i) const noexcept { return u_[i]; }
  // Index of the single unit coefficient if the row was added by addBound, else -1.
  Eigen::Index unitIndex(Eigen::Index i) const noexcept { return unit_[static_cast<std::size_t>(i)]; }

  double damping = 0.0;  // Tikhonov weight μ ≥ 0 of this level (NaN/negative → 0, capped at 1e8)

 private:
  Eigen::MatrixXd At_;  // n × capacity: row i of the level is column i (contiguous)
  Eigen::VectorXd l_, u_;
  std::vector<Eigen::Index> unit_;
  Eigen::Index rows_ = 0;
};

struct HqpProblem {
  HqpProblem() = default;
  HqpProblem(Eigen::Index n_vars, std::span<const Eigen::Index> capacity_per_level);

  Eigen::Index numVars() const noexcept { return n_vars; }
  Eigen::Index n_vars = 0;
  std::vector<Level> levels;
};

enum class Side : std::uint8_t { Lower, Upper, Equal };

struct ActiveRow {
  Eigen::Index row;
  Side side;  // bound attained or violated (Equal for equality rows)
};

struct LevelResult {
  double residual_norm = 0.0;                 // ||w_k||₂ at the returned x
  std::vector<ActiveRow> active;              // rows at or beyond a bound at x (tol 1e-9·scale)
  std::vector<Eigen::Index> rejected_rows;    // rows refused as invalid input
};

struct HqpSolution {
  Eigen::VectorXd x;
  std::vector<LevelResult> levels;  // one per problem level
  int iterations = 0;               // active-set iterations (one per equality-QP solve)
  int levels_solved = 0;            // levels [0, levels_solved) are optimal (all, unless MaxIterations)
  Status status = Status::InvalidInput;
};

struct HqpOptions {
  int max_iterations = 500;          // per solve, all levels together
  double rank_tolerance = 1e-10;     // relative to the rows' scale
  double feasibility_tolerance = 1e-9;  // relative to max(1, |bound|)
  bool warm_start = true;
  // Shortcuts that give the same solution up to rounding (docs/solver.md, "Fast paths"): an
  // explicit nullspace basis for a level with few free directions and many active rows, and no
  // rank factorisation when frozen unit rows cover every variable. false runs the general path
  // everywhere (for tests).
  bool fast_paths = true;
};

class HqpSolver {
 public:
  explicit HqpSolver(HqpOptions options = {});
  ~HqpSolver();
  HqpSolver(HqpSolver&&) noexcept;
  HqpSolver& operator=(HqpSolver&&) noexcept;

  // Size all workspaces for problems shaped like `shape` (same n, level count and capacities).
  // Allocates; call once, outside the control loop. Also resets the warm start.
  void reserve(const HqpProblem& shape);
  // A solution object pre-sized for the reserved shape (filling it in solve() does not allocate).
  HqpSolution makeSolution() const;

  // Solve. Never throws, never allocates (once reserved and given a makeSolution() object),
  // never returns NaN/Inf. Returns sol.status.
  Status solve(const HqpProblem& problem, HqpSolution& sol) noexcept;

  void resetWarmStart() noexcept;
  const HqpOptions& options() const noexcept { return options_; }
  void setOptions(const HqpOptions& o) noexcept { options_ = o; }

 private:
  struct Impl;
  HqpOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace capstack::solver
