// Capsule-capsule closest points: capstack's analytic kernel vs fcl::distance on the same
// 100 000 random pairs (radius 0.02-0.1 m, segment 0.1-0.4 m, centres in a 1 m cube, fixed
// seed). FCL gets precomputed CollisionObjects, one reused request, result.clear() per query.
// capstack runs as single calls and through each batched layout (SIMD lanes over pairs):
//   batch     arrays a[i], b[i] of capsules                (closest_points_capsule_capsule_batch)
//   pairs     one capsule array + index pairs              (closest_points_capsule_pairs)
//   prepared  prepared segments + PreparedPairRef, as the collision matrix calls it
//             (segments prepared once outside the loop, like FCL's objects)
// Reports ns_per_pair for each and prints "ratio fcl/<variant>" (and batch over single) at the end.
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fcl/geometry/shape/capsule.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/distance.h>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "capstack/geometry/capsule_batch.hpp"
#include "capstack/geometry/capsule_distance.hpp"

namespace cg = capstack::geometry;

namespace {

constexpr std::size_t kPairs = 100000;

struct Data {
  std::vector<cg::CapsuleSegment> a, b;
  std::vector<fcl::CollisionObjectd> fa, fb;
};

fcl::CollisionObjectd to_fcl(const cg::CapsuleSegment& c) {
  const Eigen::Vector3d d = c.p1 - c.p0;
  const double len = d.norm();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = 0.5 * (c.p0 + c.p1);
  X.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), d / len).toRotationMatrix();
  return fcl::CollisionObjectd(std::make_shared<fcl::Capsuled>(c.radius, len), X);
}

const Data& data() {
  static const Data d = [] {
    Data out;
    std::mt19937_64 rng(12345);
    std::uniform_real_distribution<double> pos(0.0, 1.0), rad(0.02, 0.1), len(0.1, 0.4);
    std::normal_distribution<double> n(0.0, 1.0);
    auto capsule = [&] {
      const Eigen::Vector3d c(pos(rng), pos(rng), pos(rng));
      const Eigen::Vector3d dir = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
      const Eigen::Vector3d half = 0.5 * len(rng) * dir;
      return cg::CapsuleSegment{c - half, c + half, rad(rng)};
    };
    for (std::size_t i = 0; i < kPairs; ++i) {
      out.a.push_back(capsule());
      out.b.push_back(capsule());
      out.fa.push_back(to_fcl(out.a.back()));
      out.fb.push_back(to_fcl(out.b.back()));
    }
    return out;
  }();
  return d;
}

void set_counters(benchmark::State& state) {
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(kPairs));
  // Rate of (kPairs * 1e-9) per second, inverted: nanoseconds per pair.
  state.counters["ns_per_pair"] =
      benchmark::Counter(static_cast<double>(kPairs) * 1e-9,
                         benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

void BM_capstack_capsule_capsule(benchmark::State& state) {
  const Data& d = data();
  for (auto _ : state) {
    double sum = 0.0;
    for (std::size_t i = 0; i < kPairs; ++i) {
      const cg::SignedDistancePair r = cg::closest_points_capsule_capsule(d.a[i], d.b[i]);
      sum += r.distance + r.p_WA.x();
    }
    benchmark::DoNotOptimize(sum);
  }
  set_counters(state);
}

void BM_capstack_capsule_capsule_batch(benchmark::State& state) {
  const Data& d = data();
  std::vector<cg::SignedDistancePair> out(kPairs);
  for (auto _ : state) {
    cg::closest_points_capsule_capsule_batch(d.a, d.b, out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  set_counters(state);
}

// All 2 * kPairs capsules in one array, pair i = (i, kPairs + i).
void BM_capstack_capsule_pairs_batch(benchmark::State& state) {
  const Data& d = data();
  std::vector<cg::CapsuleSegment> all(d.a);
  all.insert(all.end(), d.b.begin(), d.b.end());
  std::vector<cg::CapsulePairIndex> pairs(kPairs);
  for (std::size_t i = 0; i < kPairs; ++i)
    pairs[i] = {static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(kPairs + i)};
  std::vector<cg::SignedDistancePair> out(kPairs);
  for (auto _ : state) {
    cg::closest_points_capsule_pairs(all, pairs, out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  set_counters(state);
}

void BM_capstack_prepared_pairs_batch(benchmark::State& state) {
  const Data& d = data();
  std::vector<cg::PreparedSegment> segments;
  std::vector<double> radii;
  for (const auto* side : {&d.a, &d.b})
    for (const cg::CapsuleSegment& c : *side) {
      segments.push_back(cg::prepare_segment(c.p0.data(), c.p1.data()));
      radii.push_back(c.radius);
    }
  std::vector<cg::SignedDistancePair> out(kPairs);
  std::vector<cg::PreparedPairRef> refs(kPairs);
  for (std::size_t i = 0; i < kPairs; ++i)
    refs[i] = {static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(kPairs + i), &out[i], nullptr};
  for (auto _ : state) {
    cg::closest_points_prepared_capsule_pairs(segments, radii, refs);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  set_counters(state);
}

void BM_fcl_capsule_capsule(benchmark::State& state) {
  const Data& d = data();
  const fcl::DistanceRequestd request(true);  // nearest points, like capstack computes
  fcl::DistanceResultd result;
  for (auto _ : state) {
    double sum = 0.0;
    for (std::size_t i = 0; i < kPairs; ++i) {
      result.clear();
      fcl::distance(&d.fa[i], &d.fb[i], request, result);
      sum += result.min_distance + result.nearest_points[0].x();
    }
    benchmark::DoNotOptimize(sum);
  }
  set_counters(state);
}

BENCHMARK(BM_capstack_capsule_capsule)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_capstack_capsule_capsule_batch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_capstack_capsule_pairs_batch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_capstack_prepared_pairs_batch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fcl_capsule_capsule)->Unit(benchmark::kMillisecond);

class RecordingReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      const auto it = r.counters.find("ns_per_pair");
      if (it == r.counters.end()) continue;
      // With --benchmark_repetitions the median is the number to compare.
      if (r.run_type == Run::RT_Iteration && ns_per_pair.count(r.run_name.function_name) == 0) {
        ns_per_pair[r.run_name.function_name] = it->second.value;
      } else if (r.run_type == Run::RT_Aggregate && r.aggregate_name == "median") {
        ns_per_pair[r.run_name.function_name] = it->second.value;
      }
    }
  }
  std::map<std::string, double> ns_per_pair;
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;

  // Sanity: both libraries agree on the separated pairs.
  const Data& d = data();
  double worst = 0.0;
  int separated = 0;
  fcl::DistanceResultd result;
  for (std::size_t i = 0; i < 10000; ++i) {
    const double ours = cg::closest_points_capsule_capsule(d.a[i], d.b[i]).distance;
    if (ours <= 0.0) continue;
    result.clear();
    fcl::distance(&d.fa[i], &d.fb[i], fcl::DistanceRequestd(true), result);
    worst = std::max(worst, std::abs(result.min_distance - ours));
    ++separated;
  }
  std::printf("check: %d separated pairs, max |d_fcl - d_capstack| = %.3g m\n", separated, worst);

  RecordingReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  const auto& m = reporter.ns_per_pair;
  const auto fcl_it = m.find("BM_fcl_capsule_capsule");
  const auto single = m.find("BM_capstack_capsule_capsule");
  const std::pair<const char*, const char*> variants[] = {{"capstack", "BM_capstack_capsule_capsule"},
                                                          {"capstack_batch", "BM_capstack_capsule_capsule_batch"},
                                                          {"capstack_pairs", "BM_capstack_capsule_pairs_batch"},
                                                          {"capstack_prepared", "BM_capstack_prepared_pairs_batch"}};
  for (const auto& [label, name] : variants) {
    const auto it = m.find(name);
    if (it == m.end()) continue;
    std::printf("ns/pair %s = %.2f\n", label, it->second);
    if (fcl_it != m.end()) std::printf("ratio fcl/%s = %.2f\n", label, fcl_it->second / it->second);
    if (single != m.end() && it != single) std::printf("ratio capstack/%s = %.2f  (single call over batch)\n", label, single->second / it->second);
  }
  if (fcl_it != m.end()) std::printf("ns/pair fcl = %.2f\n", fcl_it->second);
  return 0;
}
