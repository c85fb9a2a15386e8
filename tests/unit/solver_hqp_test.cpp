// Tests of the hierarchical QP solver against an independent reference: a cascade of dense
// problems, each level solved by exhaustive enumeration of row states with a minimum-norm
// constrained least-squares solve per candidate (Eigen SVD/COD, no active-set logic).

// GCC 12 reports false null dereferences inside inlined Eigen expression code at -O2.
#pragma GCC diagnostic ignored "-Wnull-dereference"

#include "capstack/solver/hqp.hpp"
#include "capstack/solver/dense_qr.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

using namespace capstack::solver;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

// ---------------------------------------------------------------------------------------------
// Reference

struct RRow {
  VectorXd a;
  double l, u;
};
using RLevel = std::vector<RRow>;

double dist(double v, double l, double u) { return v > u ? v - u : (v < l ? v - l : 0.0); }

double levelCost(const RLevel& lv, const VectorXd& x) {
  double s = 0.0;
  for (const auto& r : lv) {
    const double d = dist(r.a.dot(x), r.l, r.u);
    s += d * d;
  }
  return s;
}

// Minimum-norm least-squares solution by SVD with an absolute singular-value cutoff (relative
// cutoffs misjudge blocks that are zero up to rounding, e.g. rows projected on their own nullspace).
VectorXd pinvSolve(const MatrixXd& A, const VectorXd& b, double cutoff, Index* rank = nullptr) {
  Eigen::JacobiSVD<MatrixXd> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const VectorXd& sv = svd.singularValues();
  VectorXd y = VectorXd::Zero(A.cols());
  Index rk = 0;
  for (Index i = 0; i < sv.size(); ++i) {
    if (sv[i] <= cutoff) continue;
    ++rk;
    y += svd.matrixV().col(i) * (svd.matrixU().col(i).dot(b) / sv[i]);
  }
  if (rank) *rank = rk;
  return y;
}

// min-norm minimiser of ||M x − t||² subject to E x = e. False when E x = e is inconsistent.
bool eqLsq(const MatrixXd& E, const VectorXd& e, const MatrixXd& M, const VectorXd& t, Index n, VectorXd& x) {
  constexpr double kCut = 1e-10;
  VectorXd x0 = VectorXd::Zero(n);
  MatrixXd N = MatrixXd::Identity(n, n);
  if (E.rows() > 0) {
    Index rk = 0;
    x0 = pinvSolve(E, e, kCut, &rk);
    if ((E * x0 - e).norm() > 1e-9 * (1.0 + e.norm())) return false;
    Eigen::JacobiSVD<MatrixXd> svd(E, Eigen::ComputeFullV);
    N = svd.matrixV().rightCols(n - rk);
  }
  if (N.cols() == 0 || M.rows() == 0) {
    x = x0;
    return true;
  }
  x = x0 + N * pinvSolve(M * N, t - M * x0, kCut);
  return true;
}

struct Enumerator {
  Index n;
  const RLevel& level;
  const std::vector<RRow>& hard;  // lo ≤ c x ≤ hi
  bool tiebreak = false;          // level rows are the x_j = 0 rows of min ||x||: always LS
  double best = INFINITY;
  VectorXd best_x;
  std::vector<int> st;  // level rows: 0 inside, 1 LS→u, 2 LS→l, 3 pin u, 4 pin l; hard: 0 free, 3 pin hi, 4 pin lo

  void run() {
    st.assign(level.size() + hard.size(), 0);
    rec(0, 0);
  }
  void rec(std::size_t i, Index pinned) {
    if (pinned > n) return;
    if (i == st.size()) {
      evaluate();
      return;
    }
    const bool is_level = i < level.size();
    const RRow& r = is_level ? level[i] : hard[i - level.size()];
    std::vector<int> opts;
    if (is_level && tiebreak) {
      opts = {1};
    } else if (r.l == r.u) {
      opts = is_level ? std::vector<int>{1, 3} : std::vector<int>{3};
    } else {
      opts.push_back(0);
      if (std::isfinite(r.u)) {
        if (is_level) opts.push_back(1);
        opts.push_back(3);
      }
      if (std::isfinite(r.l)) {
        if (is_level) opts.push_back(2);
        opts.push_back(4);
      }
    }
    // Optional pins beyond n are never needed (an independent subset defines the same face);
    // forced pins (l == u) can be many and dependent, so they are not counted.
    const bool forced = opts.size() == 1;
    for (int o : opts) {
      st[i] = o;
      rec(i + 1, pinned + (o >= 3 && !forced ? 1 : 0));
    }
  }
  void evaluate() {
    std::vector<const RRow*> eq, ls;
    std::vector<double> eb, lb;
    for (std::size_t i = 0; i < st.size(); ++i) {
      const RRow& r = i < level.size() ? level[i] : hard[i - level.size()];
      switch (st[i]) {
        case 1: ls.push_back(&r); lb.push_back(r.u); break;
        case 2: ls.push_back(&r); lb.push_back(r.l); break;
        case 3: eq.push_back(&r); eb.push_back(r.u); break;
        case 4: eq.push_back(&r); eb.push_back(r.l); break;
        default: break;
      }
    }
    MatrixXd E(static_cast<Index>(eq.size()), n), M(static_cast<Index>(ls.size()), n);
    VectorXd e(E.rows()), t(M.rows());
    for (Index i = 0; i < E.rows(); ++i) {
      E.row(i) = eq[static_cast<std::size_t>(i)]->a.transpose();
      e[i] = eb[static_cast<std::size_t>(i)];
    }
    for (Index i = 0; i < M.rows(); ++i) {
      M.row(i) = ls[static_cast<std::size_t>(i)]->a.transpose();
      t[i] = lb[static_cast<std::size_t>(i)];
    }
    VectorXd x;
    if (!eqLsq(E, e, M, t, n, x)) return;
    for (const auto& h : hard) {
      const double v = h.a.dot(x);
      const double tol = 1e-9 * (1.0 + std::abs(v));
      if (v > h.u + tol || v < h.l - tol) return;
    }
    const double c = levelCost(level, x);
    if (c < best) {
      best = c;
      best_x = x;
    }
  }
};

struct RefResult {
  std::vector<double> cost;  // optimal squared violation per level
  VectorXd x;
};

RefResult referenceCascade(Index n, const std::vector<RLevel>& levels) {
  RefResult out;
  std::vector<RRow> hard;
  VectorXd x = VectorXd::Zero(n);
  for (const auto& lv : levels) {
    Enumerator en{n, lv, hard, false, INFINITY, {}, {}};
    en.run();
    out.cost.push_back(en.best);
    x = en.best_x;
    for (const auto& r : lv) {
      const double w = dist(r.a.dot(x), r.l, r.u);
      hard.push_back({r.a, r.l + w, r.u + w});
    }
  }
  RLevel origin;
  for (Index j = 0; j < n; ++j) origin.push_back({VectorXd::Unit(n, j), 0.0, 0.0});
  Enumerator tb{n, origin, hard, true, INFINITY, {}, {}};
  tb.run();
  out.x = tb.best_x;
  return out;
}

// ---------------------------------------------------------------------------------------------
// Random problems

enum class Category { Mixed, RankDeficient, Conflicting, Infeasible, Redundant, AllEquality, AllInequality, PinnedBounds };
constexpr int kCategories = 8;

struct Generated {
  Index n;
  std::vector<RLevel> levels;
};

Generated randomProblem(std::mt19937& rng, Category cat) {
  std::uniform_int_distribution<int> nd(2, 5), ld(2, 4), rd(1, 3), kind(0, 4);
  std::normal_distribution<double> N01(0.0, 1.0);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Generated g;
  g.n = nd(rng);
  const int L = ld(rng);
  int total = 0;
  std::vector<RRow> all;
  for (int k = 0; k < L; ++k) {
    RLevel lv;
    int m = rd(rng);
    if (total + m > 8) m = std::max(1, 8 - total);
    for (int i = 0; i < m; ++i) {
      RRow r{VectorXd(g.n), 0.0, 0.0};
      for (Index j = 0; j < g.n; ++j) r.a[j] = N01(rng);
      int kd = kind(rng);
      if (cat == Category::AllEquality) kd = 0;
      if (cat == Category::AllInequality) kd = 1 + kd % 3;
      if (cat == Category::PinnedBounds) kd = (kd % 2 == 0) ? 4 : 3;
      const double c = U(rng), h = std::abs(U(rng));
      switch (kd) {
        case 0: r.l = r.u = c; break;               // equality
        case 1: r.l = -INFINITY; r.u = c; break;    // one-sided
        case 2: r.l = c; r.u = INFINITY; break;
        case 3: r.l = c - h; r.u = c + h; break;    // double bound
        default: r.l = r.u = c; break;              // double bound with l == u
      }
      // Category-specific structure, built from rows that exist already.
      if (!all.empty() || !lv.empty()) {
        std::vector<RRow> pool = all;
        pool.insert(pool.end(), lv.begin(), lv.end());
        std::uniform_int_distribution<std::size_t> pick(0, pool.size() - 1);
        const RRow& o = pool[pick(rng)];
        const RRow& o2 = pool[pick(rng)];
        const bool apply = std::uniform_real_distribution<double>(0, 1)(rng) < 0.5;
        if (apply) {
          switch (cat) {
            case Category::RankDeficient: r.a = 0.7 * o.a - 1.3 * o2.a; break;
            case Category::Redundant: r.a = o.a; r.l = o.l; r.u = o.u; break;
            case Category::Conflicting: r.a = o.a; r.l = r.u = c + 2.0; break;
            case Category::Infeasible:
              r.a = -2.0 * o.a;
              r.l = -INFINITY;
              r.u = -2.0 * (std::isfinite(o.u) ? o.u : o.l) - 1.0 - h;
              break;
            default: break;
          }
        }
      }
      lv.push_back(r);
    }
    if (cat == Category::Infeasible && lv.size() >= 1) {
      // Make the level self-contradictory: a·x ≥ 1 and a·x ≤ −1.
      RRow r1{lv[0].a, 1.0, INFINITY}, r2{lv[0].a, -INFINITY, -1.0};
      if (total + static_cast<int>(lv.size()) + 2 <= 9) {
        lv.push_back(r1);
        lv.push_back(r2);
      }
    }
    total += static_cast<int>(lv.size());
    all.insert(all.end(), lv.begin(), lv.end());
    g.levels.push_back(lv);
    if (total >= 8) break;
  }
  return g;
}

HqpProblem toProblem(const Generated& g, Index extra_capacity = 2) {
  std::vector<Index> caps;
  for (const auto& lv : g.levels) caps.push_back(static_cast<Index>(lv.size()) + extra_capacity);
  HqpProblem p(g.n, caps);
  for (std::size_t k = 0; k < g.levels.size(); ++k)
    for (const auto& r : g.levels[k]) p.levels[k].addRow(r.a.transpose(), r.l, r.u);
  return p;
}

// KKT of the last level at x: min Σ dist² subject to the upper levels' rows held in the band
// [l + w, u + w] of their violation w at x. Checks primal feasibility and stationarity with
// correctly signed multipliers on the tight rows (enumeration over sign patterns).
double kktResidual(const Generated& g, const VectorXd& x) {
  const Index n = g.n;
  std::vector<RRow> tight;
  std::vector<int> sgn;  // +1 at upper (ν ≤ 0), -1 at lower (ν ≥ 0), 0 pinned (free)
  for (std::size_t k = 0; k + 1 < g.levels.size(); ++k) {
    for (const auto& r : g.levels[k]) {
      const double v = r.a.dot(x);
      const double w = dist(v, r.l, r.u);
      const double lo = r.l + w, hi = r.u + w;
      const double tol = 1e-7 * (1.0 + std::abs(v));
      const bool at_hi = std::abs(v - hi) <= tol, at_lo = std::abs(v - lo) <= tol;
      if (lo == hi || (at_hi && at_lo)) {
        tight.push_back(r);
        sgn.push_back(0);
      } else if (at_hi) {
        tight.push_back(r);
        sgn.push_back(1);
      } else if (at_lo) {
        tight.push_back(r);
        sgn.push_back(-1);
      }
    }
  }
  VectorXd grad = VectorXd::Zero(n);
  for (const auto& r : g.levels.back()) grad += dist(r.a.dot(x), r.l, r.u) * r.a;
  const std::size_t m = tight.size();
  std::vector<std::size_t> ineq;
  for (std::size_t i = 0; i < m; ++i)
    if (sgn[i] != 0) ineq.push_back(i);
  double best = INFINITY;
  // Enumerate which sign-constrained multipliers are allowed to be nonzero.
  const std::size_t combos = std::size_t{1} << std::min<std::size_t>(ineq.size(), 12);
  for (std::size_t mask = 0; mask < combos; ++mask) {
    std::vector<std::size_t> cols;
    for (std::size_t i = 0; i < m; ++i) {
      if (sgn[i] == 0) cols.push_back(i);
    }
    for (std::size_t j = 0; j < ineq.size() && j < 12; ++j)
      if (mask & (std::size_t{1} << j)) cols.push_back(ineq[j]);
    MatrixXd C(n, static_cast<Index>(cols.size()));
    for (std::size_t j = 0; j < cols.size(); ++j) C.col(static_cast<Index>(j)) = tight[cols[j]].a;
    VectorXd nu = VectorXd::Zero(C.cols());
    if (C.cols() > 0) nu = pinvSolve(C, grad, 1e-10);
    bool signs_ok = true;
    for (std::size_t j = 0; j < cols.size(); ++j) {
      const int s = sgn[cols[j]];
      if ((s == 1 && nu[static_cast<Index>(j)] > 1e-7) || (s == -1 && nu[static_cast<Index>(j)] < -1e-7)) signs_ok = false;
    }
    if (!signs_ok) continue;
    best = std::min(best, (grad - C * nu).norm());
  }
  return best;
}

#if defined(__SANITIZE_ADDRESS__)
constexpr int kProblemsPerCategory = 60;
#else
constexpr int kProblemsPerCategory = 400;
#endif

// The kernels run with the instruction set picked at load time (AVX2+FMA where the CPU has it);
// KernelsOf switches them for a scope, so the baseline (SSE2) set is checked too.
struct KernelsOf {
  explicit KernelsOf(dense::KernelIsa isa) : previous(dense::activeKernels()) {
    available = dense::selectKernels(isa);
  }
  ~KernelsOf() { dense::selectKernels(previous); }
  dense::KernelIsa previous;
  bool available = false;
};

void matchesReferenceCascadeOnRandomProblems() {
  std::mt19937 rng(20240611);
  HqpSolver solver;
  int checked = 0, max_iter_hits = 0;
  double worst_cost = 0.0, worst_kkt = 0.0, worst_x = 0.0;
  for (int c = 0; c < kCategories; ++c) {
    for (int t = 0; t < kProblemsPerCategory; ++t) {
      const Generated g = randomProblem(rng, static_cast<Category>(c));
      HqpProblem prob = toProblem(g);
      solver.reserve(prob);
      HqpSolution sol = solver.makeSolution();
      const Status st = solver.solve(prob, sol);
      ASSERT_EQ(st, Status::Solved) << "category " << c << " problem " << t;
      const RefResult ref = referenceCascade(g.n, g.levels);
      for (std::size_t k = 0; k < g.levels.size(); ++k) {
        const double mine = levelCost(g.levels[k], sol.x);
        const double err = std::abs(mine - ref.cost[k]) / std::max(1.0, ref.cost[k]);
        worst_cost = std::max(worst_cost, err);
        ASSERT_LE(err, 1e-8) << "category " << c << " problem " << t << " level " << k
                             << " mine " << mine << " ref " << ref.cost[k];
        EXPECT_NEAR(sol.levels[k].residual_norm * sol.levels[k].residual_norm, mine, 1e-12 * (1.0 + mine));
      }
      // Tie-break: x is the unique minimum-norm lexicographic optimum.
      const double xerr = (sol.x - ref.x).norm() / (1.0 + ref.x.norm());
      worst_x = std::max(worst_x, xerr);
      EXPECT_LE(xerr, 1e-6) << "category " << c << " problem " << t;
      const double kkt = kktResidual(g, sol.x);
      worst_kkt = std::max(worst_kkt, kkt);
      EXPECT_LE(kkt, 1e-7) << "category " << c << " problem " << t;
      // Same answer from the warm start (re-solve the identical problem).
      HqpSolution sol2 = solver.makeSolution();
      solver.solve(prob, sol2);
      EXPECT_LE((sol2.x - sol.x).norm(), 1e-7 * (1.0 + sol.x.norm()));
      max_iter_hits += sol.status == Status::MaxIterations;
      ++checked;
    }
  }
  std::printf("checked %d problems: worst relative level-cost error %.3g, worst x error %.3g, "
              "worst KKT residual %.3g\n", checked, worst_cost, worst_x, worst_kkt);
  EXPECT_EQ(max_iter_hits, 0);
}

TEST(SolverHqp, MatchesReferenceCascadeOnRandomProblems) { matchesReferenceCascadeOnRandomProblems(); }

TEST(SolverHqp, MatchesReferenceCascadeWithBaselineKernels) {
  KernelsOf k(dense::KernelIsa::Baseline);
  ASSERT_TRUE(k.available);
  matchesReferenceCascadeOnRandomProblems();
}

// The warm start (working sets, row sides, levels deferred because they ended satisfied, the
// speculative first jump) must not change the answer when the next problem differs: each
// problem is followed by perturbed versions of itself (bounds and coefficients moved enough
// that levels turn from feasible to infeasible and back), all solved warm and checked against
// the reference.
TEST(SolverHqp, WarmStartAfterPerturbedPredecessorsMatchesReference) {
  std::mt19937 rng(977);
  std::normal_distribution<double> N01(0.0, 1.0);
  HqpSolver solver;
  int checked = 0;
  double worst_cost = 0.0, worst_x = 0.0;
  for (int c = 0; c < kCategories; ++c) {
    for (int t = 0; t < kProblemsPerCategory / 4; ++t) {
      Generated g = randomProblem(rng, static_cast<Category>(c));
      HqpProblem prob = toProblem(g);
      solver.reserve(prob);
      HqpSolution sol = solver.makeSolution();
      for (int step = 0; step < 4; ++step) {
        if (step > 0) {
          const double scale = step == 2 ? 0.5 : 0.05;  // a large change between small ones
          for (auto& lv : g.levels) {
            for (auto& r : lv) {
              for (Index j = 0; j < g.n; ++j) r.a[j] += 0.2 * scale * N01(rng);
              const double shift = scale * N01(rng);
              const bool eq = r.l == r.u;
              if (std::isfinite(r.l)) r.l += shift;
              if (std::isfinite(r.u)) r.u = eq ? r.l : r.u + shift;
            }
          }
          prob = toProblem(g);
        }
        const Status st = solver.solve(prob, sol);
        ASSERT_EQ(st, Status::Solved) << "category " << c << " problem " << t << " step " << step;
        const RefResult ref = referenceCascade(g.n, g.levels);
        for (std::size_t k = 0; k < g.levels.size(); ++k) {
          const double mine = levelCost(g.levels[k], sol.x);
          const double err = std::abs(mine - ref.cost[k]) / std::max(1.0, ref.cost[k]);
          worst_cost = std::max(worst_cost, err);
          ASSERT_LE(err, 1e-8) << "category " << c << " problem " << t << " step " << step << " level " << k;
        }
        const double xerr = (sol.x - ref.x).norm() / (1.0 + ref.x.norm());
        worst_x = std::max(worst_x, xerr);
        EXPECT_LE(xerr, 1e-6) << "category " << c << " problem " << t << " step " << step;
        ++checked;
      }
    }
  }
  std::printf("checked %d warm-started problems: worst relative level-cost error %.3g, worst x error %.3g\n",
              checked, worst_cost, worst_x);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Behaviour tests

// The benchmark's shape: 22 variables; box ±1; 30 one-sided rows; two 6-row tasks; posture.
struct ControlLoopProblem {
  static constexpr Index n = 22;
  std::mt19937 rng{7};
  std::normal_distribution<double> N01{0.0, 1.0};
  MatrixXd A1 = MatrixXd::Zero(30, n), A2 = MatrixXd::Zero(12, n);
  VectorXd u1 = VectorXd::Zero(30), b2 = VectorXd::Zero(12), b3 = VectorXd::Zero(n);
  HqpProblem prob{n, std::vector<Index>{22, 30, 12, 22}};

  ControlLoopProblem() {
    for (Index i = 0; i < A1.size(); ++i) A1.data()[i] = N01(rng);
    for (Index i = 0; i < A2.size(); ++i) A2.data()[i] = N01(rng);
    for (Index i = 0; i < 30; ++i) u1[i] = 0.3 * N01(rng) - 0.1;
    for (Index i = 0; i < 12; ++i) b2[i] = 0.5 * N01(rng);
    for (Index i = 0; i < n; ++i) b3[i] = 0.1 * N01(rng);
    fill();
  }
  void drift(double step) {
    for (Index i = 0; i < A1.size(); ++i) A1.data()[i] += step * N01(rng);
    for (Index i = 0; i < A2.size(); ++i) A2.data()[i] += step * N01(rng);
    for (Index i = 0; i < 30; ++i) u1[i] += step * N01(rng);
    for (Index i = 0; i < 12; ++i) b2[i] += step * N01(rng);
    for (Index i = 0; i < n; ++i) b3[i] += step * N01(rng);
    fill();
  }
  void fill() {
    auto& L = prob.levels;
    for (auto& lv : L) lv.clear();
    for (Index j = 0; j < n; ++j) L[0].addBound(j, -1.0, 1.0);
    for (Index i = 0; i < 30; ++i) L[1].addRow(A1.row(i), -kInf, u1[i]);
    for (Index i = 0; i < 12; ++i) L[2].addEquality(A2.row(i), b2[i]);
    for (Index j = 0; j < n; ++j) {
      Eigen::RowVectorXd e = Eigen::RowVectorXd::Unit(n, j);
      L[3].addEquality(e, b3[j]);
    }
  }
};

TEST(SolverHqp, WarmStartGivesColdAnswerWithFewerIterations) {
  ControlLoopProblem cl;
  HqpSolver warm, cold(HqpOptions{.warm_start = false});
  warm.reserve(cl.prob);
  cold.reserve(cl.prob);
  HqpSolution sw = warm.makeSolution(), sc = cold.makeSolution();
  long it_warm = 0, it_cold = 0;
  for (int tick = 0; tick < 300; ++tick) {
    cl.drift(0.002);
    ASSERT_EQ(warm.solve(cl.prob, sw), Status::Solved);
    ASSERT_EQ(cold.solve(cl.prob, sc), Status::Solved);
    EXPECT_LE((sw.x - sc.x).norm(), 1e-8) << tick;
    for (std::size_t k = 0; k < 4; ++k) EXPECT_NEAR(sw.levels[k].residual_norm, sc.levels[k].residual_norm, 1e-8);
    if (tick > 0) {
      it_warm += sw.iterations;
      it_cold += sc.iterations;
    }
  }
  std::printf("iterations over 299 drifting ticks: warm %ld, cold %ld\n", it_warm, it_cold);
  EXPECT_LT(it_warm, it_cold);
  // The benchmark shape exercises inequality activity at both inequality levels.
  EXPECT_GT(sw.levels[1].active.size(), 0u);
  // Reset makes the warm solver behave like a cold one.
  warm.resetWarmStart();
  warm.solve(cl.prob, sw);
  cold.solve(cl.prob, sc);
  EXPECT_EQ(sw.iterations, sc.iterations);
}

// The fast paths (HqpOptions::fast_paths: an explicit nullspace basis of the working set for a
// level with few free directions and many active rows, no rank factorisation when frozen unit
// rows cover every variable) must give the general path's answer. Both are run side by side,
// warm-started, on the benchmark shape (which takes both shortcuts every tick once the posture
// is given as unit rows) drifting with occasional large jumps, with both kernel sets; and on
// the small random problems of the reference test, cold and warm, with and without a posture
// level of unit rows at the bottom.
static void expectSameSolutions(const HqpSolution& a, const HqpSolution& b, double tol, const char* what, int i) {
  ASSERT_EQ(a.status, b.status) << what << " " << i;
  EXPECT_LE((a.x - b.x).norm(), tol * (1.0 + b.x.norm())) << what << " " << i;
  for (std::size_t k = 0; k < a.levels.size(); ++k)
    EXPECT_NEAR(a.levels[k].residual_norm, b.levels[k].residual_norm, tol * (1.0 + b.levels[k].residual_norm))
        << what << " " << i << " level " << k;
}

TEST(SolverHqp, FastPathsGiveTheGeneralPathsAnswer) {
  for (const auto isa : {dense::activeKernels(), dense::KernelIsa::Baseline}) {
    KernelsOf kernels(isa);
    ASSERT_TRUE(kernels.available);
    ControlLoopProblem cl;
    HqpProblem unit(cl.n, std::vector<Index>{22, 30, 12, 22});
    HqpSolver fast, general(HqpOptions{.fast_paths = false}), fast_cold(HqpOptions{.warm_start = false});
    fast.reserve(unit);
    general.reserve(unit);
    fast_cold.reserve(unit);
    HqpSolution sf = fast.makeSolution(), sg = general.makeSolution(), sc = fast_cold.makeSolution();
    double worst = 0.0;
    for (int tick = 0; tick < 300; ++tick) {
      cl.drift(tick % 50 == 49 ? 0.05 : 0.002);
      // The same problem with the posture as unit rows (addBound with l == u).
      for (std::size_t k = 0; k < 3; ++k) unit.levels[k] = cl.prob.levels[k];
      unit.levels[3].clear();
      for (Index j = 0; j < cl.n; ++j) unit.levels[3].addBound(j, cl.b3[j], cl.b3[j]);
      ASSERT_EQ(fast.solve(unit, sf), Status::Solved) << tick;
      ASSERT_EQ(general.solve(unit, sg), Status::Solved) << tick;
      ASSERT_EQ(fast_cold.solve(unit, sc), Status::Solved) << tick;
      expectSameSolutions(sf, sg, 1e-8, "anchor, fast vs general, tick", tick);
      expectSameSolutions(sc, sg, 1e-8, "anchor, fast cold vs general, tick", tick);
      worst = std::max(worst, (sf.x - sg.x).norm());
      // General posture rows (e_j added with addRow) take the factorised rank test.
      HqpSolution sr = fast.makeSolution();
      HqpSolver rows;
      rows.reserve(cl.prob);
      ASSERT_EQ(rows.solve(cl.prob, sr), Status::Solved) << tick;
      expectSameSolutions(sr, sg, 1e-8, "anchor, posture as general rows, tick", tick);
    }
    std::printf("anchor shape, %s kernels: worst |x_fast - x_general| %.3g\n",
                isa == dense::KernelIsa::Baseline ? "baseline" : "default", worst);
  }

  std::mt19937 rng(4242);
  std::normal_distribution<double> N01(0.0, 1.0);
  int checked = 0;
  for (int c = 0; c < kCategories; ++c) {
    for (int t = 0; t < kProblemsPerCategory / 4; ++t) {
      const Generated g = randomProblem(rng, static_cast<Category>(c));
      for (const bool posture : {false, true}) {
        HqpProblem prob = toProblem(g);
        if (posture) {
          std::vector<Index> caps;
          for (const auto& lv : prob.levels) caps.push_back(lv.capacity());
          caps.push_back(g.n);
          HqpProblem withPosture(g.n, caps);
          for (std::size_t k = 0; k < prob.levels.size(); ++k) withPosture.levels[k] = prob.levels[k];
          for (Index j = 0; j < g.n; ++j) {  // each variable pinned (l == u) at a random value
            const double v = 0.3 * N01(rng);
            withPosture.levels.back().addBound(j, v, v);
          }
          prob = std::move(withPosture);
        }
        for (const bool warm : {false, true}) {
          HqpSolver fast(HqpOptions{.warm_start = warm}), general(HqpOptions{.warm_start = warm, .fast_paths = false});
          fast.reserve(prob);
          general.reserve(prob);
          HqpSolution sf = fast.makeSolution(), sg = general.makeSolution();
          // Twice: the second solve starts from the first one's working sets when warm.
          for (int rep = 0; rep < 2; ++rep) {
            ASSERT_EQ(fast.solve(prob, sf), Status::Solved) << "category " << c << " problem " << t;
            ASSERT_EQ(general.solve(prob, sg), Status::Solved) << "category " << c << " problem " << t;
            expectSameSolutions(sf, sg, 1e-7, "random problem", checked);
          }
        }
        ++checked;
      }
    }
  }
  std::printf("random problems, fast vs general path: %d compared\n", checked);
}

TEST(SolverHqp, DampingBoundsTheSolutionNearSingularity) {
  // Two nearly parallel rows asking for contradictory-ish values: undamped x explodes.
  const Index n = 3;
  HqpProblem prob(n, std::vector<Index>{2});
  Eigen::RowVector3d a1(1.0, 0.0, 0.0), a2(1.0, 1e-7, 0.0);
  prob.levels[0].addEquality(a1, 1.0);
  prob.levels[0].addEquality(a2, 1.1);
  HqpSolver solver;
  solver.reserve(prob);
  HqpSolution sol = solver.makeSolution();
  ASSERT_EQ(solver.solve(prob, sol), Status::Solved);
  EXPECT_GT(sol.x.norm(), 1e5);  // the exact solution: x2 = 1e6
  const double mu = 0.1;
  prob.levels[0].damping = mu;
  ASSERT_EQ(solver.solve(prob, sol), Status::Solved);
  Eigen::Matrix<double, 2, 3> A;
  A << a1, a2;
  const Eigen::Vector2d b(1.0, 1.1);
  const Eigen::Vector3d expected = (A.transpose() * A + mu * mu * Eigen::Matrix3d::Identity()).ldlt().solve(A.transpose() * b);
  EXPECT_LE((sol.x - expected).norm(), 1e-9);
  EXPECT_LE(sol.x.norm(), b.norm() / (2.0 * mu) + 1e-12);  // ||(AᵀA+μ²)⁻¹Aᵀ|| ≤ 1/(2μ)
  // A damped level's violated rows are frozen: a lower level cannot change them.
  HqpProblem two(n, std::vector<Index>{2, 3});
  two.levels[0].addEquality(a1, 1.0);
  two.levels[0].addEquality(a2, 1.1);
  two.levels[0].damping = mu;
  for (Index j = 0; j < n; ++j) two.levels[1].addBound(j, 5.0, 5.0);
  solver.reserve(two);
  HqpSolution s2 = solver.makeSolution();
  ASSERT_EQ(solver.solve(two, s2), Status::Solved);
  EXPECT_LE((A * s2.x - A * expected).norm(), 1e-9);
}

TEST(SolverHqp, MaxIterationsReturnsAFeasibleImprovingIterate) {
  ControlLoopProblem cl;
  HqpSolver full;
  full.reserve(cl.prob);
  HqpSolution ref = full.makeSolution();
  ASSERT_EQ(full.solve(cl.prob, ref), Status::Solved);
  ASSERT_GT(ref.iterations, 3);
  for (int budget = 0; budget < ref.iterations; ++budget) {
    HqpSolver s(HqpOptions{.max_iterations = budget, .warm_start = false});
    s.reserve(cl.prob);
    HqpSolution sol = s.makeSolution();
    ASSERT_EQ(s.solve(cl.prob, sol), Status::MaxIterations) << budget;
    EXPECT_TRUE(sol.x.allFinite());
    EXPECT_LE(sol.iterations, budget);
    ASSERT_LT(sol.levels_solved, 4);
    // Levels that completed keep their optimal violation; the box (level 0) always holds. A
    // satisfiable level is met to the feasibility tolerance (1e-9 per row, relative to the row
    // norm, ≈ 5 here), so its residual is zero to a few 1e-9 in both solves (rounding decides).
    for (int k = 0; k < sol.levels_solved; ++k)
      EXPECT_NEAR(sol.levels[static_cast<std::size_t>(k)].residual_norm, ref.levels[static_cast<std::size_t>(k)].residual_norm, 5e-9);
    if (sol.levels_solved >= 1) {
      EXPECT_LE(sol.x.lpNorm<Eigen::Infinity>(), 1.0 + 1e-9);
    }
  }
}

TEST(SolverHqp, InvalidRowsAreRejectedAndTheRestSolved) {
  std::mt19937 rng(3);
  const Generated g = randomProblem(rng, Category::Mixed);
  HqpProblem clean = toProblem(g, 3), dirty = toProblem(g, 3);
  const Eigen::RowVectorXd ones = Eigen::RowVectorXd::Ones(g.n);
  Eigen::RowVectorXd nan_row = ones;
  nan_row[0] = std::nan("");
  Eigen::RowVectorXd inf_row = ones;
  inf_row[1] = kInf;
  const Index r_nan = dirty.levels[0].addRow(nan_row, 0.0, 1.0);
  const Index r_lu = dirty.levels[1].addRow(ones, 2.0, 1.0);       // l > u
  const Index r_nanb = dirty.levels[1].addRow(ones, std::nan(""), 1.0);
  const Index r_inf = dirty.levels[0].addRow(inf_row, 0.0, 0.0);
  const Index r_bad_bound = dirty.levels[1].addRow(ones, kInf, kInf);
  HqpSolver solver;
  solver.reserve(dirty);
  HqpSolution sd = solver.makeSolution(), sc = solver.makeSolution();
  ASSERT_EQ(solver.solve(dirty, sd), Status::RowsRejected);
  EXPECT_EQ(sd.levels[0].rejected_rows, (std::vector<Index>{r_nan, r_inf}));
  EXPECT_EQ(sd.levels[1].rejected_rows, (std::vector<Index>{r_lu, r_nanb, r_bad_bound}));
  ASSERT_EQ(solver.solve(clean, sc), Status::Solved);
  EXPECT_TRUE(sd.x.allFinite());
  EXPECT_LE((sd.x - sc.x).norm(), 1e-12);
  for (const auto& lv : sd.levels) EXPECT_TRUE(std::isfinite(lv.residual_norm));
}

TEST(SolverHqp, ShapeMismatchIsInvalidInputWithZeroX) {
  HqpProblem a(3, std::vector<Index>{2}), b(4, std::vector<Index>{2});
  HqpSolver solver;
  solver.reserve(a);
  HqpSolution sol = solver.makeSolution();
  sol.x.setConstant(5.0);
  EXPECT_EQ(solver.solve(b, sol), Status::InvalidInput);
  EXPECT_TRUE(sol.x.isZero());
  HqpProblem c(3, std::vector<Index>{2, 2});
  EXPECT_EQ(solver.solve(c, sol), Status::InvalidInput);
}

TEST(SolverHqp, InequalitiesAtEveryLevelAndMinimumNormTieBreak) {
  // Level 0: x0 + x1 ≥ 2 (one-sided), level 1: −1 ≤ x0 − x1 ≤ 1 (double), nothing else:
  // the minimum-norm optimum is x = (1, 1, 0).
  HqpProblem prob(3, std::vector<Index>{1, 1});
  prob.levels[0].addRow(Eigen::RowVector3d(1, 1, 0), 2.0, kInf);
  prob.levels[1].addRow(Eigen::RowVector3d(1, -1, 0), -1.0, 1.0);
  HqpSolver solver;
  solver.reserve(prob);
  HqpSolution sol = solver.makeSolution();
  ASSERT_EQ(solver.solve(prob, sol), Status::Solved);
  EXPECT_LE((sol.x - Eigen::Vector3d(1, 1, 0)).norm(), 1e-12);
  ASSERT_EQ(sol.levels[0].active.size(), 1u);
  EXPECT_EQ(sol.levels[0].active[0].side, Side::Lower);
  EXPECT_TRUE(sol.levels[1].active.empty());
}
