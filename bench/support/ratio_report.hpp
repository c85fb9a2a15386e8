#pragma once
// Runs the registered benchmarks and then prints, for each (ours, reference) pair of benchmark
// names, the reference's time over ours: the side-by-side ratio the targets are stated in. The
// time is the benchmark's `median_us` counter where it times each call itself (the median call,
// as the goals are stated; untimed set-up in the loop does not count), else its CPU time per
// iteration (so that other load on the machine skews both sides less); the median over
// repetitions either way.
// Pass --benchmark_repetitions=N to get medians over N runs (default here: 5).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace capstack::bench {

class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      const std::string name = r.run_name.function_name;
      // Keep the median aggregate when there are repetitions, else the single run.
      const auto median = r.counters.find("median_us");
      const double seconds = median != r.counters.end()
                                 ? 1e-6 * median->second.value
                                 : r.GetAdjustedCPUTime() / benchmark::GetTimeUnitMultiplier(r.time_unit);
      if (r.run_type == Run::RT_Aggregate && r.aggregate_name == "median") median_[name] = seconds;
      else if (r.run_type == Run::RT_Iteration && median_.count(name) == 0) single_[name] = seconds;
    }
  }
  // Median time per call [s], or -1 when the benchmark did not run.
  double time(const std::string& name) const {
    if (auto it = median_.find(name); it != median_.end()) return it->second;
    if (auto it = single_.find(name); it != single_.end()) return it->second;
    return -1.0;
  }

 private:
  std::map<std::string, double> median_, single_;
};

// A fixed time to compare against (e.g. a published figure or a real-time budget) [s].
struct FixedReference {
  std::string ours, label;
  double seconds;
};

inline int runWithRatios(int argc, char** argv, const std::vector<std::pair<std::string, std::string>>& ours_vs_reference,
                         const std::vector<FixedReference>& fixed = {}) {
  std::vector<char*> args(argv, argv + argc);
  std::string reps = "--benchmark_repetitions=5";
  bool has_reps = false;
  for (int i = 1; i < argc; ++i) has_reps = has_reps || std::string(argv[i]).rfind("--benchmark_repetitions", 0) == 0;
  if (!has_reps) args.push_back(reps.data());
  std::string agg = "--benchmark_report_aggregates_only=true";
  args.push_back(agg.data());
  int n = static_cast<int>(args.size());
  benchmark::Initialize(&n, args.data());
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  for (const auto& [ours, ref] : ours_vs_reference) {
    const double a = reporter.time(ours), b = reporter.time(ref);
    if (a > 0 && b > 0) std::printf("ratio %s / %s = %.2f  (reference time over ours; > 1 means capstack is faster)\n", ref.c_str(), ours.c_str(), b / a);
  }
  for (const auto& f : fixed) {
    const double a = reporter.time(f.ours);
    if (a > 0) std::printf("ratio %s / %s = %.2f\n", f.label.c_str(), f.ours.c_str(), f.seconds / a);
  }
  benchmark::Shutdown();
  return 0;
}

}  // namespace capstack::bench
