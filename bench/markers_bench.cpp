// Marker pipeline cost per camera frame: capstack's detection + pose (MarkerPipeline::process:
// detection through the TagDetector wrapper, ½-pixel correction, undistortion, IPPE with both
// solutions, object map) vs a bare apriltag_detector_detect call with the same detector settings
// on the same frames, in the same run. 640×480 and 1280×720 synthetic frames with three tags at
// 0.6, 1.2 and 2 m, quad decimation 1 and 2, one thread. Prints each pair's time ratio and the
// pipeline's overhead over the bare library call (goal: < 10 %).
//   build/release/bin/bench_markers [--benchmark_repetitions=N]
#include "capstack/perception/marker_pipeline.hpp"
#include "capstack/perception/tag_render.hpp"


#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <memory>
#include <string>

using namespace capstack::perception;

namespace {

CameraConfig camera(int w, int h) {
  CameraConfig c;
  c.name = "bench";
  c.width = w;
  c.height = h;
  const double f = 600.0 * w / 640.0;
  c.K = {f, f, (w - 1) / 2.0, (h - 1) / 2.0};
  c.distortion = {-0.05, 0.01, 0.0, 0.0, 0.0};
  return c;
}

Eigen::Isometry3d tagAt(const Eigen::Vector3d& p, double yaw) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = p;
  X.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()).toRotationMatrix() * Eigen::Vector3d(1, -1, -1).asDiagonal();
  return X;
}

struct Setup {
  PerceptionConfig config;
  cv::Mat image;
};

const Setup& setup(int w, int h, int decimate) {
  static std::map<std::tuple<int, int, int>, std::unique_ptr<Setup>> cache;
  auto& s = cache[{w, h, decimate}];
  if (!s) {
    s = std::make_unique<Setup>();
    s->config.cameras.push_back(camera(w, h));
    s->config.detector.decimate = decimate;
    s->config.detector.refine_edges = true;
    s->config.detector.threads = 1;
    s->config.objects.push_back(ObjectSpec{0, "ball", Role::Obstacle, capstack::geometry::Sphere{0.08}, Eigen::Isometry3d::Identity(), "", ""});
    s->image = renderTags(s->config.cameras[0], {{0, 0.16, tagAt({-0.15, 0.05, 0.6}, 0.4)},
                                                 {1, 0.16, tagAt({0.25, -0.1, 1.2}, -0.3)},
                                                 {2, 0.16, tagAt({0.0, 0.2, 2.0}, 0.2)}});
  }
  return *s;
}

void BM_Pipeline(benchmark::State& state) {
  const Setup& s = setup(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  MarkerPipeline pipeline(s.config);
  FrameResult out;
  double t = 0.0;
  for (auto _ : state) {
    pipeline.process("bench", s.image, t, out);
    t += 0.03;
    benchmark::DoNotOptimize(out.tags.data());
  }
  if (out.tags.size() != 3) state.SkipWithError("expected 3 tags");
  state.counters["tags"] = static_cast<double>(out.tags.size());
}

void BM_BareApriltag(benchmark::State& state) {
  const Setup& s = setup(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  apriltag_family_t* fam = tag36h11_create();
  apriltag_detector_t* td = apriltag_detector_create();
  apriltag_detector_add_family_bits(td, fam, s.config.detector.max_hamming);
  td->quad_decimate = static_cast<float>(*s.config.detector.decimate);
  td->quad_sigma = static_cast<float>(s.config.detector.blur);
  td->nthreads = s.config.detector.threads;
  td->decode_sharpening = s.config.detector.sharpening;
  td->refine_edges = *s.config.detector.refine_edges;
  image_u8_t im{s.image.cols, s.image.rows, static_cast<int32_t>(s.image.step[0]), s.image.data};
  int n = 0;
  for (auto _ : state) {
    zarray_t* dets = apriltag_detector_detect(td, &im);
    n = zarray_size(dets);
    apriltag_detections_destroy(dets);
  }
  apriltag_detector_destroy(td);
  tag36h11_destroy(fam);
  if (n != 3) state.SkipWithError("expected 3 tags");
  state.counters["tags"] = n;
}

const std::vector<std::vector<int64_t>> kArgs = {{640, 480, 1}, {640, 480, 2}, {1280, 720, 1}, {1280, 720, 2}};

}  // namespace

BENCHMARK(BM_Pipeline)->ArgsProduct({{640}, {480}, {1, 2}})->ArgsProduct({{1280}, {720}, {1, 2}});
BENCHMARK(BM_BareApriltag)->ArgsProduct({{640}, {480}, {1, 2}})->ArgsProduct({{1280}, {720}, {1, 2}});

int main(int argc, char** argv) {
  std::vector<char*> args(argv, argv + argc);
  std::string reps = "--benchmark_repetitions=5", agg = "--benchmark_report_aggregates_only=true";
  bool has_reps = false;
  for (int i = 1; i < argc; ++i) has_reps = has_reps || std::string(argv[i]).rfind("--benchmark_repetitions", 0) == 0;
  if (!has_reps) args.push_back(reps.data());
  args.push_back(agg.data());
  int n = static_cast<int>(args.size());
  benchmark::Initialize(&n, args.data());
  // Keyed by the full benchmark name (function and arguments).
  struct Reporter : benchmark::ConsoleReporter {
    std::map<std::string, double> median;
    void ReportRuns(const std::vector<Run>& runs) override {
      ConsoleReporter::ReportRuns(runs);
      for (const Run& r : runs)
        if (r.run_type == Run::RT_Aggregate && r.aggregate_name == "median") median[r.run_name.str()] = r.GetAdjustedCPUTime();
    }
    double time(const std::string& name) const {
      const auto it = median.find(name);
      return it == median.end() ? -1.0 : it->second;
    }
  } reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  for (const auto& a : kArgs) {
    const std::string suffix = "/" + std::to_string(a[0]) + "/" + std::to_string(a[1]) + "/" + std::to_string(a[2]);
    const double ours = reporter.time("BM_Pipeline" + suffix), bare = reporter.time("BM_BareApriltag" + suffix);
    if (ours > 0 && bare > 0)
      std::printf("%4lldx%-4lld decimate %lld: pipeline %.2f ms, bare apriltag_detector_detect %.2f ms, ratio bare/ours %.3f, overhead %+.1f %%\n",
                  static_cast<long long>(a[0]), static_cast<long long>(a[1]), static_cast<long long>(a[2]), ours * 1e-6, bare * 1e-6,
                  bare / ours, (ours / bare - 1.0) * 100.0);
  }
  benchmark::Shutdown();
  return 0;
}
