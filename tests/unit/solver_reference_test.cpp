// The HQP solver against an independent dense QP cascade (Goldfarb–Idnani per level, from
// scratch, tests/support/reference_cascade.hpp) on problems of control-loop size: the demo
// robot's default stack over a run of control ticks (with an obstacle), and the published anchor
// shape with drifting random data. The enumeration reference of solver_hqp_test covers the small
// corner cases; this one covers the sizes the controller really solves.
#include "capstack/solver/hqp.hpp"
#include "demo_controller.hpp"
#include "reference_cascade.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <random>

using namespace capstack;
using solver::HqpProblem;
using solver::HqpSolution;
using solver::HqpSolver;
using solver::Status;
using Eigen::Index;

namespace {

// Well-conditioned problems: both solvers' per-level violation norms agree, and so does x (the minimum-norm tie-break
// makes it unique; the reference's regularisation perturbs it at ~1e-8).
void expectAgree(const HqpProblem& p, const HqpSolution& sol, const std::string& what) {
  const auto ref = reference::solveCascade(p);
  ASSERT_TRUE(ref.ok) << what << ": reference failed at level " << ref.failed_level;
  ASSERT_EQ(ref.residual_norm.size(), p.levels.size());
  for (std::size_t k = 0; k < p.levels.size(); ++k) {
    const double a = sol.levels[k].residual_norm, b = ref.residual_norm[k];
    EXPECT_NEAR(a * a, b * b, 1e-7 * std::max(1.0, b * b)) << what << " level " << k;
  }
  EXPECT_LE((sol.x - ref.x).norm(), 1e-5 * std::max(1.0, ref.x.norm())) << what;
}

// The demo stack with a ball, as the controller poses it: joint bounds that carry the
// acceleration window, collision rows that never ask for more than a tick can deliver. The
// reference must solve most ticks; on those, the constraint levels are satisfied by both and
// every task level agrees within 1e-6 relative (docs/solver.md, "Conditioning"). Before the
// acceleration-limited rows (main of 2026-12-17) only the first task level met 1e-6; lower ones
// needed a 3 % slack: velocity bounds and collision rows formed thin wedges in which a violation
// at the feasibility tolerance of an upper level bought a visibly better lower level.
TEST(SolverReference, DemoStackOverControlTicks) {
  auto c = scenario::buildController(test::demoScenario());
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.35, -0.3, 0.95);
  c->collisions().setObject("ball", geometry::Sphere{0.05}, X);
  auto& left = test::frameTask(*c, "left_wrist");
  auto& right = test::frameTask(*c, "right_wrist");
  int sampled = 0, compared = 0, with_collision_rows = 0;
  double worst_excess = 0.0;  // largest relative excess of a task level over the reference
  int max_iterations = 0;     // of any tick's solve (a warm solve at the cap is retried cold)
  for (int k = 0; k < 3000; ++k) {
    const double t = k * 0.002;
    left.setTargetPosition({0.3 + 0.1 * std::sin(0.7 * t), 0.1 - 0.35 * std::sin(0.5 * t), 1.1});
    right.setTargetPosition({0.3 + 0.1 * std::cos(0.7 * t), -0.1 + 0.35 * std::sin(0.5 * t), 1.05});
    c->tick(0.002);
    max_iterations = std::max(max_iterations, c->solution().iterations);
    if (k % 10 != 0) continue;
    ++sampled;
    const auto& p = c->problem();
    const auto& sol = c->solution();
    ASSERT_EQ(sol.status, Status::Solved) << "tick " << k;
    const auto ref = reference::solveCascade(p);
    if (!ref.ok) continue;
    ++compared;
    with_collision_rows += p.levels[1].rows() > 0;
    for (std::size_t l = 0; l < 2; ++l) {
      EXPECT_LE(sol.levels[l].residual_norm, 1e-8) << "tick " << k << " level " << l;
      EXPECT_LE(ref.residual_norm[l], 1e-8) << "tick " << k << " level " << l;
    }
    for (std::size_t l = 2; l < p.levels.size(); ++l) {
      const double a = sol.levels[l].residual_norm, b = ref.residual_norm[l];
      EXPECT_LE(a * a, b * b + 1e-6 * std::max(1.0, b * b)) << "tick " << k << " level " << l;
      worst_excess = std::max(worst_excess, (a * a - b * b) / std::max(1.0, b * b));
    }
  }
  std::printf("compared %d of %d ticks; worst relative excess of a task level %.3g; at most %d iterations per solve\n",
              compared, sampled, worst_excess, max_iterations);
  // No solve of the 3000 ticks reaches the controller's iteration cap (docs/solver.md,
  // "Conditioning on near-degenerate ticks": a row the working set cannot hold used to cycle).
  EXPECT_LT(max_iterations, controller::ControllerOptions{}.solver.max_iterations);
  EXPECT_EQ(sampled, 300);
  EXPECT_GE(compared, sampled / 2) << "the reference failed on too many ticks";
  EXPECT_GT(with_collision_rows, 50);  // the comparison covers active collision levels
}

TEST(SolverReference, AnchorShapeDrifting) {
  constexpr Index n = 22;
  std::mt19937 rng(7);
  std::normal_distribution<double> N01(0.0, 1.0);
  Eigen::MatrixXd A1(30, n), A2(12, n);
  Eigen::VectorXd u1(30), b2(12), b3(n);
  for (Index i = 0; i < A1.size(); ++i) A1.data()[i] = N01(rng);
  for (Index i = 0; i < A2.size(); ++i) A2.data()[i] = N01(rng);
  for (Index i = 0; i < 30; ++i) u1[i] = 0.3 * N01(rng) - 0.1;
  for (Index i = 0; i < 12; ++i) b2[i] = 0.5 * N01(rng);
  for (Index i = 0; i < n; ++i) b3[i] = 0.1 * N01(rng);
  HqpProblem p(n, std::vector<Index>{22, 30, 12, 22});
  HqpSolver s;
  s.reserve(p);
  HqpSolution sol = s.makeSolution();
  for (int t = 0; t < 200; ++t) {
    const double step = 0.02;
    for (Index i = 0; i < A1.size(); ++i) A1.data()[i] += step * N01(rng);
    for (Index i = 0; i < A2.size(); ++i) A2.data()[i] += step * N01(rng);
    for (Index i = 0; i < 30; ++i) u1[i] += step * N01(rng);
    for (auto& lv : p.levels) lv.clear();
    for (Index j = 0; j < n; ++j) p.levels[0].addBound(j, -1.0, 1.0);
    for (Index i = 0; i < 30; ++i) p.levels[1].addRow(A1.row(i), -solver::kInf, u1[i]);
    for (Index i = 0; i < 12; ++i) p.levels[2].addEquality(A2.row(i), b2[i]);
    for (Index j = 0; j < n; ++j) p.levels[3].addBound(j, b3[j], b3[j]);
    ASSERT_EQ(s.solve(p, sol), Status::Solved) << "problem " << t;
    expectAgree(p, sol, "problem " + std::to_string(t));
  }
}

}  // namespace
