// solve() must not touch the heap once the solver is reserved. Every allocation path of this
// executable (operator new, Eigen's aligned_malloc, std containers) ends in malloc/calloc/
// realloc/aligned variants; they are replaced here by counting wrappers around glibc's.
// Sanitizer builds supply their own malloc, so the count is skipped there.

#include "capstack/solver/hqp.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstddef>
#include <cstdio>
#include <random>

#if defined(__SANITIZE_ADDRESS__)
#define CAPSTACK_COUNT_MALLOC 0
#else
#define CAPSTACK_COUNT_MALLOC 1
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}
namespace {
std::atomic<long> g_allocs{0};
std::atomic<bool> g_counting{false};
inline void count() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace
extern "C" {
void* malloc(std::size_t n) {
  count();
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  count();
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  count();
  return __libc_realloc(p, n);
}
void* memalign(std::size_t al, std::size_t n) {
  count();
  return __libc_memalign(al, n);
}
void* aligned_alloc(std::size_t al, std::size_t n) {
  count();
  return __libc_memalign(al, n);
}
int posix_memalign(void** out, std::size_t al, std::size_t n) {
  count();
  *out = __libc_memalign(al, n);
  return *out ? 0 : 12;
}
void free(void* p) { __libc_free(p); }
}
#endif

using namespace capstack::solver;
using Eigen::Index;

TEST(SolverNoAlloc, SolveDoesNotAllocateWhileRowCountsVary) {
#if !CAPSTACK_COUNT_MALLOC
  GTEST_SKIP() << "allocation counting is unavailable under the sanitizers";
#else
  constexpr Index n = 22;
  std::mt19937 rng(11);
  std::normal_distribution<double> N01(0.0, 1.0);
  std::uniform_int_distribution<int> rows(0, 30);
  HqpProblem prob(n, std::vector<Index>{22, 30, 12, 22});
  HqpSolver solver;
  solver.reserve(prob);
  HqpSolution sol = solver.makeSolution();
  Eigen::RowVectorXd a(n);
  // Sanity: the counter sees allocations at all.
  g_allocs = 0;
  g_counting = true;
  { std::vector<double> probe(100); probe[5] = 1.0; asm volatile("" : : "r"(probe.data()) : "memory"); }
  g_counting = false;
  ASSERT_GT(g_allocs.load(), 0);

  long during = 0;
  int statuses_ok = 0;
  for (int tick = 0; tick < 200; ++tick) {
    for (auto& lv : prob.levels) lv.clear();
    for (Index j = 0; j < n; ++j) prob.levels[0].addBound(j, -1.0, 1.0);
    const int m1 = rows(rng);  // collision rows come and go
    for (int i = 0; i < m1; ++i) {
      for (Index j = 0; j < n; ++j) a[j] = N01(rng);
      prob.levels[1].addRow(a, -kInf, 0.3 * N01(rng));
    }
    for (int i = 0; i < 12; ++i) {
      for (Index j = 0; j < n; ++j) a[j] = N01(rng);
      prob.levels[2].addEquality(a, N01(rng));
    }
    for (Index j = 0; j < n; ++j) prob.levels[3].addBound(j, 0.1 * N01(rng), 0.1 * N01(rng) + 0.2);
    if (tick % 17 == 0) prob.levels[2].damping = 0.05;
    if (tick % 17 == 1) prob.levels[2].damping = 0.0;
    if (tick % 13 == 0) {  // an invalid row must be rejected without allocating either
      a.setConstant(std::nan(""));
      prob.levels[1].addRow(a, 0.0, 1.0);
    }
    g_allocs = 0;
    g_counting = true;
    const Status st = solver.solve(prob, sol);
    g_counting = false;
    during += g_allocs.load();
    statuses_ok += (st == Status::Solved || st == Status::RowsRejected);
    if (st != Status::Solved && st != Status::RowsRejected) std::printf("tick %d: %s after %d iterations\n", tick, toString(st), sol.iterations);
  }
  EXPECT_EQ(during, 0);
  EXPECT_EQ(statuses_ok, 200);
#endif
}
