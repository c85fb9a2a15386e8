// The control tick with its robot backend, as the server's loop runs it: read the measurement,
// tick the controller on it, move the obstacles, write the command. `kinematic` measures nothing
// (the reference); `mujoco` also steps the physics for one 2 ms period (4 substeps of 0.5 ms).
// Same default stack, same sine targets as bench_controller. Reported: MuJoCo's time over the
// kinematic one's (the ratio printed is kinematic / MuJoCo, < 1: the physics costs that much).
#include "robot/backend.hpp"

#include "capstack/scenario/scenario.hpp"
#include "capstack/tasks/frame_task.hpp"
#include "support/ratio_report.hpp"

#include <algorithm>
#include <chrono>
#include <vector>

using namespace capstack;

namespace {

void runTicks(benchmark::State& state, const char* backend) {
  auto c = scenario::buildController(scenario::loadScenario(std::string(CAPSTACK_SOURCE_DIR) + "/models/reemh/scenario.json"));
  auto robot = server::makeRobot(backend, server::BackendConfig{}, *c, 0.002);
  auto* left = dynamic_cast<tasks::FrameTask*>(c->stack().find("left_wrist"));
  auto* right = dynamic_cast<tasks::FrameTask*>(c->stack().find("right_wrist"));
  Eigen::VectorXd q(c->model().nq);
  std::vector<double> ticks;
  ticks.reserve(1 << 20);
  int k = 0;
  for (auto _ : state) {
    const double t = (k++) * 0.002;
    left->setTargetPosition({0.3 + 0.1 * std::sin(0.7 * t), 0.1 - 0.35 * std::sin(0.5 * t), 1.1});
    right->setTargetPosition({0.3 + 0.1 * std::cos(0.7 * t), -0.1 + 0.35 * std::sin(0.5 * t), 1.05});
    const auto start = std::chrono::steady_clock::now();
    if (robot->read(q)) c->setMeasuredConfiguration(q);
    c->tick(0.002);
    robot->syncObjects(c->collisions());
    robot->write(c->q(), c->qdot());
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (ticks.size() < ticks.capacity()) ticks.push_back(dt);
  }
  std::sort(ticks.begin(), ticks.end());
  if (!ticks.empty()) {
    state.counters["median_us"] = 1e6 * ticks[ticks.size() / 2];
    state.counters["p99_us"] = 1e6 * ticks[ticks.size() * 99 / 100];
  }
}

void BM_TickKinematic(benchmark::State& state) { runTicks(state, "kinematic"); }
void BM_TickMujoco(benchmark::State& state) { runTicks(state, "mujoco"); }
BENCHMARK(BM_TickKinematic)->MinTime(1.0);
BENCHMARK(BM_TickMujoco)->MinTime(1.0);

}  // namespace

int main(int argc, char** argv) {
  return bench::runWithRatios(argc, argv, {{"BM_TickMujoco", "BM_TickKinematic"}},
                              {{"BM_TickMujoco", "the 2 ms control period", 0.002}});
}
