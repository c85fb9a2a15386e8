// A whole control tick of the demo robot's default stack (joint limits, full self-collision
// matrix + an obstacle, both wrists, posture): kinematics, all pairs, tasks, solve, integrate.
// Goal: median under 50 µs on one core. Reported beside it: the thesis's budget of one tick at
// its 100 Hz (10 ms) over the measured median.
#include "capstack/scenario/scenario.hpp"
#include "capstack/tasks/frame_task.hpp"
#include "support/ratio_report.hpp"

#include <chrono>
#include <thread>

using namespace capstack;

namespace {

void BM_Capstack_ControlTick(benchmark::State& state) {
  auto c = scenario::buildController(scenario::loadScenario(std::string(CAPSTACK_SOURCE_DIR) + "/models/reemh/scenario.json"));
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.35, -0.3, 0.95);
  c->collisions().setObject("ball", geometry::Sphere{0.05}, X);
  auto* left = dynamic_cast<tasks::FrameTask*>(c->stack().find("left_wrist"));
  auto* right = dynamic_cast<tasks::FrameTask*>(c->stack().find("right_wrist"));
  int k = 0;
  double solve = 0.0, distances = 0.0, active_rows = 0.0;
  for (auto _ : state) {
    // Sine targets that sweep the hands across the chest, so collision rows come and go.
    const double t = (k++) * 0.002;
    left->setTargetPosition({0.3 + 0.1 * std::sin(0.7 * t), 0.1 - 0.35 * std::sin(0.5 * t), 1.1});
    right->setTargetPosition({0.3 + 0.1 * std::cos(0.7 * t), -0.1 + 0.35 * std::sin(0.5 * t), 1.05});
    const auto& rep = c->tick(0.002);
    solve += rep.timing.solve;
    distances += rep.timing.distances;
    active_rows += static_cast<double>(c->problem().levels[1].rows());
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["solve_us"] = 1e6 * solve / n;
  state.counters["distances_us"] = 1e6 * distances / n;
  state.counters["collision_rows"] = active_rows / n;
}
BENCHMARK(BM_Capstack_ControlTick)->MinTime(2.0);

}  // namespace

int main(int argc, char** argv) {
  return bench::runWithRatios(argc, argv, {}, {{"BM_Capstack_ControlTick", "thesis 100 Hz budget (10 ms)", 0.01}});
}
