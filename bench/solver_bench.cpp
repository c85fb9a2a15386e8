// HQP solver on the published anchor shape, with data drifting every solve like a control loop:
// 22 variables; level 0: 22 bounds ±1; level 1: 30 random one-sided inequalities; level 2: two
// 6-row equality tasks; level 3: 22-row posture equality. Undamped (exact) levels.
// Each solve is timed individually; counters report the median and p99 in µs.
// Anchors on this machine class (warm-started): soth ~28 µs, LexLS 12–29 µs.

#include "capstack/solver/hqp.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <random>
#include <vector>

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

const std::vector<HqpProblem>& sequence() {
  static const std::vector<HqpProblem> seq = makeSequence();
  return seq;
}

void runSolver(benchmark::State& state, bool warm) {
  const auto& seq = sequence();
  HqpSolver solver(HqpOptions{.warm_start = warm});
  solver.reserve(seq[0]);
  HqpSolution sol = solver.makeSolution();
  std::vector<double> us;
  us.reserve(1 << 20);
  std::size_t t = 0;
  long iters = 0, solves = 0, failures = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const Status st = solver.solve(seq[t], sol);
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(sol.x.data());
    if (us.size() < us.capacity()) us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    iters += sol.iterations;
    ++solves;
    failures += st != Status::Solved;
    t = (t + 1) % seq.size();
  }
  std::sort(us.begin(), us.end());
  if (!us.empty()) {
    state.counters["median_us"] = us[us.size() / 2];
    state.counters["p99_us"] = us[std::min(us.size() - 1, us.size() * 99 / 100)];
  }
  state.counters["iters_per_solve"] = static_cast<double>(iters) / static_cast<double>(std::max(1L, solves));
  state.counters["failures"] = static_cast<double>(failures);
}

void BM_HqpWarm(benchmark::State& state) { runSolver(state, true); }
void BM_HqpCold(benchmark::State& state) { runSolver(state, false); }

}  // namespace

BENCHMARK(BM_HqpWarm)->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK(BM_HqpCold)->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);

BENCHMARK_MAIN();
