// One skeleton frame through the Retargeter (outlier gate, torso frame, scaling, workspace
// clamps, straight-arm plane, One Euro filters) on a generated 30 Hz recording with an outlier
// every 50 frames, side by side with the same retargeter with the gate's bounds opened (every
// sample accepted: what rejections cost) and with the gate alone (OutlierGate::apply: its share
// of the frame). Goal: a frame in well under 1 % of the 33 ms frame period (< 10 µs).
#include "capstack/retargeting/retargeter.hpp"
#include "support/ratio_report.hpp"

#include <cmath>
#include <vector>

using namespace capstack;
using namespace capstack::retargeting;

namespace {

const std::string kUrdf = std::string(CAPSTACK_SOURCE_DIR) + "/models/reemh/reemh.urdf";

std::vector<BodyPose> recording(int n) {
  std::vector<BodyPose> frames;
  std::uint32_t seed = 3;
  auto noise = [&] { seed = seed * 1664525u + 1013904223u; return (static_cast<double>(seed >> 8) / 16777216.0 - 0.5) * 0.01; };
  for (int i = 0; i < n; ++i) {
    const double t = i / 30.0, a = 0.6 * std::sin(t);
    BodyPose p;
    p.capture_time = t;
    auto set = [&](BodyJoint j, Eigen::Vector3d x) { p[j] = {x + Eigen::Vector3d(noise(), noise(), noise()), 0.95}; };
    const Eigen::Vector3d ls(0, 0.2, 1.4), rs(0, -0.2, 1.4);
    set(BodyJoint::LeftShoulder, ls), set(BodyJoint::RightShoulder, rs);
    set(BodyJoint::LeftHip, {0, 0.12, 0.9}), set(BodyJoint::RightHip, {0, -0.12, 0.9});
    const Eigen::Vector3d le = ls + 0.3 * Eigen::Vector3d(std::sin(a), 0, -std::cos(a)), re = rs + Eigen::Vector3d(0.1, 0, -0.28);
    set(BodyJoint::LeftElbow, le), set(BodyJoint::RightElbow, re);
    set(BodyJoint::LeftWrist, le + 0.25 * Eigen::Vector3d(std::sin(2 * a), 0, -std::cos(2 * a))), set(BodyJoint::RightWrist, re + Eigen::Vector3d(0.25, 0, 0));
    set(BodyJoint::Nose, {0.1, 0, 1.6}), set(BodyJoint::LeftEar, {0, 0.07, 1.6}), set(BodyJoint::RightEar, {0, -0.07, 1.6});
    if (i % 50 == 25) p[BodyJoint::RightShoulder].p.x() += 100.0;
    frames.push_back(p);
  }
  return frames;
}

// The recording played in a loop, with a gap at every restart so that time never runs back.
struct Replay {
  std::vector<BodyPose> frames = recording(3000);
  std::size_t i = 0;
  double t0 = 0.0;
  BodyPose next() {
    BodyPose p = frames[i % frames.size()];
    p.capture_time += t0;
    if (++i % frames.size() == 0) t0 += 100.0 + static_cast<double>(frames.size()) / 30.0;
    return p;
  }
};

void run(benchmark::State& state, const RetargetConfig& cfg) {
  const model::RobotModel m = model::loadUrdfFile(kUrdf);
  kinematics::KinematicsData kin(m);
  kinematics::forwardKinematics(m, kin, m.neutralConfiguration());
  Retargeter rt(m, cfg);
  Replay replay;
  for (auto _ : state) benchmark::DoNotOptimize(rt.update(replay.next(), kin).arms[0].wrist);
}

void BM_Retarget_Gated(benchmark::State& state) { run(state, RetargetConfig{}); }
BENCHMARK(BM_Retarget_Gated);

void BM_Retarget_GateOpen(benchmark::State& state) {
  RetargetConfig cfg;
  cfg.outliers.max_speed = 1e12;
  cfg.outliers.bone_tolerance = 1e12;
  run(state, cfg);
}
BENCHMARK(BM_Retarget_GateOpen);

void BM_OutlierGate_Apply(benchmark::State& state) {
  OutlierGate gate(GateParams{}, 0.5);
  Replay replay;
  for (auto _ : state) {
    BodyPose p = replay.next();
    gate.apply(p);
    benchmark::DoNotOptimize(p.joints[0].p);
  }
}
BENCHMARK(BM_OutlierGate_Apply);

}  // namespace

int main(int argc, char** argv) {
  return bench::runWithRatios(argc, argv, {{"BM_Retarget_Gated", "BM_Retarget_GateOpen"}},
                              {{"BM_Retarget_Gated", "the 10 us goal", 10e-6}});
}
