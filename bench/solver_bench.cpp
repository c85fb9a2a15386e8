// HQP solver benchmarks, each side by side with the independent reference cascade (a dense QP per
// level solved from scratch by Goldfarb–Idnani, tests/support/reference_cascade.hpp):
//  * the demo robot's default stack (joint limits, self-collision avoidance, both wrists,
//    posture), problems recorded from 2000 control ticks with sine wrist targets through the
//    body and replayed in order; and the same with a ball obstacle near the right hand
//    (DemoBall: harder, see docs/solver.md; the reference fails on many of those problems, the
//    `failures` counter says how many, so its time there is only indicative);
//  * the published anchor shape with data drifting every solve like a control loop: 22
//    variables; level 0: 22 bounds ±1; level 1: 30 random one-sided inequalities; level 2: two
//    6-row equality tasks; level 3: 22-row posture equality. Undamped (exact) levels.
// Each solve is timed individually; counters report the median and p99 in µs (the ratios printed
// at the end use the medians), iterations per solve (mean and max) and cap_hits_per_1k (solves
// per 1000 that reached max_iterations and were retried cold). Before each solve the next problem is copied into one live problem
// outside the timed call, as a controller's tasks write their rows into the same problem every
// tick: the solver reads rows that are in cache, not the 34 MB of recorded problems (read in
// place, they cost the anchor solve ~1.6 µs of cache misses). Not PauseTiming(): its system calls
// right before each solve slowed the anchor solve by 3–6 % on this VM. The "Time" column includes
// the copy. The solver's kernels use AVX2+FMA where the CPU has it; AnchorWarmBaseline runs the
// SSE2 set.
// Anchors on this machine class (warm-started): soth ~28 µs, LexLS 12–29 µs.

#include "capstack/scenario/scenario.hpp"
#include "capstack/solver/dense_qr.hpp"
#include "capstack/solver/hqp.hpp"
#include "capstack/tasks/frame_task.hpp"
#include "reference_cascade.hpp"
#include "support/ratio_report.hpp"

#include <algorithm>
#include <chrono>
#include <random>
#include <vector>

using namespace capstack;
using namespace capstack::solver;
using Eigen::Index;

namespace {

constexpr Index kN = 22;
constexpr int kTicks = 2000;  // distinct drifting problems, replayed in order

std::vector<HqpProblem> makeSequence() {
  std::mt19937 rng(42);
  std::normal_distribution<double> N01(0.0, 1.0);
  Eigen::MatrixXd A1(30, kN), A2(12, kN);
  Eigen::VectorXd u1(30), b2(12), b3(kN);
  for (Index i = 0; i < A1.size(); ++i) A1.data()[i] = N01(rng);
  for (Index i = 0; i < A2.size(); ++i) A2.data()[i] = N01(rng);
  for (Index i = 0; i < 30; ++i) u1[i] = 0.3 * N01(rng) - 0.1;
  for (Index i = 0; i < 12; ++i) b2[i] = 0.5 * N01(rng);
  for (Index i = 0; i < kN; ++i) b3[i] = 0.1 * N01(rng);
  const double step = 0.002;
  std::vector<HqpProblem> seq;
  seq.reserve(kTicks);
  for (int t = 0; t < kTicks; ++t) {
    for (Index i = 0; i < A1.size(); ++i) A1.data()[i] += step * N01(rng);
    for (Index i = 0; i < A2.size(); ++i) A2.data()[i] += step * N01(rng);
    for (Index i = 0; i < 30; ++i) u1[i] += step * N01(rng);
    for (Index i = 0; i < 12; ++i) b2[i] += step * N01(rng);
    for (Index i = 0; i < kN; ++i) b3[i] += step * N01(rng);
    HqpProblem p(kN, std::vector<Index>{22, 30, 12, 22});
    for (Index j = 0; j < kN; ++j) p.levels[0].addBound(j, -1.0, 1.0);
    for (Index i = 0; i < 30; ++i) p.levels[1].addRow(A1.row(i), -kInf, u1[i]);
    for (Index i = 0; i < 12; ++i) p.levels[2].addEquality(A2.row(i), b2[i]);
    for (Index j = 0; j < kN; ++j) p.levels[3].addBound(j, b3[j], b3[j]);
    seq.push_back(std::move(p));
  }
  return seq;
}

// The problems the demo controller solved, tick after tick.
std::vector<HqpProblem> recordDemoStack(bool ball) {
  auto c = scenario::buildController(scenario::loadScenario(std::string(CAPSTACK_SOURCE_DIR) + "/models/reemh/scenario.json"));
  if (ball) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Eigen::Vector3d(0.35, -0.3, 0.95);
    c->collisions().setObject("ball", geometry::Sphere{0.05}, X);
  }
  auto* left = dynamic_cast<tasks::FrameTask*>(c->stack().find("left_wrist"));
  auto* right = dynamic_cast<tasks::FrameTask*>(c->stack().find("right_wrist"));
  std::vector<HqpProblem> seq;
  seq.reserve(kTicks);
  for (int k = 0; k < kTicks; ++k) {
    const double t = k * 0.002;
    left->setTargetPosition({0.3 + 0.1 * std::sin(0.7 * t), 0.1 - 0.35 * std::sin(0.5 * t), 1.1});
    right->setTargetPosition({0.3 + 0.1 * std::cos(0.7 * t), -0.1 + 0.35 * std::sin(0.5 * t), 1.05});
    c->tick(0.002);
    seq.push_back(c->problem());
  }
  return seq;
}

const std::vector<HqpProblem>& anchorSequence() {
  static const std::vector<HqpProblem> seq = makeSequence();
  return seq;
}

const std::vector<HqpProblem>& demoSequence() {
  static const std::vector<HqpProblem> seq = recordDemoStack(false);
  return seq;
}

const std::vector<HqpProblem>& demoBallSequence() {
  static const std::vector<HqpProblem> seq = recordDemoStack(true);
  return seq;
}

void reportTimes(benchmark::State& state, std::vector<double>& us) {
  std::sort(us.begin(), us.end());
  if (!us.empty()) {
    state.counters["median_us"] = us[us.size() / 2];
    state.counters["p99_us"] = us[std::min(us.size() - 1, us.size() * 99 / 100)];
  }
}

void runSolver(benchmark::State& state, const std::vector<HqpProblem>& seq, bool warm) {
  HqpSolver solver(HqpOptions{.warm_start = warm});
  solver.reserve(seq[0]);
  HqpSolution sol = solver.makeSolution();
  std::vector<double> us;
  us.reserve(1 << 20);
  std::size_t t = 0;
  long iters = 0, solves = 0, failures = 0, cap_hits = 0;
  int max_iters = 0;
  HqpProblem live = seq[0];
  for (auto _ : state) {
    live.levels = seq[t].levels;
    const auto t0 = std::chrono::steady_clock::now();
    const Status st = solver.solve(live, sol);
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(sol.x.data());
    if (us.size() < us.capacity()) us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    iters += sol.iterations;
    max_iters = std::max(max_iters, sol.iterations);
    // A warm solve that reached the cap was retried cold (its iterations count both runs).
    cap_hits += sol.iterations >= solver.options().max_iterations;
    ++solves;
    failures += st != Status::Solved;
    t = (t + 1) % seq.size();
  }
  reportTimes(state, us);
  state.counters["iters_per_solve"] = static_cast<double>(iters) / static_cast<double>(std::max(1L, solves));
  state.counters["failures"] = static_cast<double>(failures);
  state.counters["max_iters"] = max_iters;
  state.counters["cap_hits_per_1k"] = 1000.0 * static_cast<double>(cap_hits) / static_cast<double>(std::max(1L, solves));
}

// The reference solves every problem from scratch (it has no warm start). `failures`: problems
// it reported infeasible (a thin wedge below its dependence threshold, docs/solver.md).
void runReference(benchmark::State& state, const std::vector<HqpProblem>& seq) {
  std::vector<double> us;
  us.reserve(1 << 16);
  std::size_t t = 0;
  long failures = 0;
  HqpProblem live = seq[0];
  for (auto _ : state) {
    live.levels = seq[t].levels;
    const auto t0 = std::chrono::steady_clock::now();
    const auto ref = reference::solveCascade(live);
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(ref.x.data());
    if (us.size() < us.capacity()) us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    failures += !ref.ok;
    t = (t + 1) % seq.size();
  }
  reportTimes(state, us);
  state.counters["failures"] = static_cast<double>(failures);
}

void BM_Hqp_DemoStackWarm(benchmark::State& state) { runSolver(state, demoSequence(), true); }
void BM_Reference_DemoStack(benchmark::State& state) { runReference(state, demoSequence()); }
void BM_Hqp_DemoBallWarm(benchmark::State& state) { runSolver(state, demoBallSequence(), true); }
void BM_Reference_DemoBall(benchmark::State& state) { runReference(state, demoBallSequence()); }
void BM_Hqp_AnchorWarm(benchmark::State& state) { runSolver(state, anchorSequence(), true); }
void BM_Hqp_AnchorCold(benchmark::State& state) { runSolver(state, anchorSequence(), false); }
// The same with the baseline (SSE2) kernels, as on a CPU without AVX2/FMA.
void BM_Hqp_AnchorWarmBaseline(benchmark::State& state) {
  const auto previous = dense::activeKernels();
  dense::selectKernels(dense::KernelIsa::Baseline);
  runSolver(state, anchorSequence(), true);
  dense::selectKernels(previous);
}
void BM_Reference_Anchor(benchmark::State& state) { runReference(state, anchorSequence()); }

}  // namespace

BENCHMARK(BM_Hqp_DemoStackWarm)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Reference_DemoStack)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Hqp_DemoBallWarm)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Reference_DemoBall)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Hqp_AnchorWarm)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Hqp_AnchorCold)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Hqp_AnchorWarmBaseline)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Reference_Anchor)->Unit(benchmark::kMicrosecond);

int main(int argc, char** argv) {
  return bench::runWithRatios(argc, argv,
                              {{"BM_Hqp_DemoStackWarm", "BM_Reference_DemoStack"},
                               {"BM_Hqp_DemoBallWarm", "BM_Reference_DemoBall"},
                               {"BM_Hqp_AnchorWarm", "BM_Reference_Anchor"},
                               {"BM_Hqp_AnchorWarm", "BM_Hqp_AnchorCold"}},
                              {{"BM_Hqp_AnchorWarm", "10 us goal", 10e-6},
                               {"BM_Hqp_AnchorWarm", "soth ~28 us", 28e-6}});
}
