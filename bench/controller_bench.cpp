// A whole control tick of the demo robot's default stack (joint limits, full self-collision
// matrix, both wrists, posture; and the same with a ball obstacle): kinematics, all pairs, tasks,
// solve, integrate.
// The same for the generated 32-joint humanoid (tests/data/humanoid32: ~850 self pairs; joint
// limits, self-collision avoidance on all pairs, both hands, posture), with the broad phase on
// and off (every live pair computed exactly), and the ratio of the two.
// Goal: median under 50 µs on one core. Reported beside it: the thesis's budget of one tick at
// its 100 Hz (10 ms) over the measured median. Counters also say how the motion looks to a servo:
// iterations per solve, the largest joint acceleration (and its ratio to a_max) and the chatter
// ticks (a joint reversing with |q̇| > 0.5 rad/s on both sides; goal 0).
#include "capstack/controller/motion_stats.hpp"
#include "capstack/scenario/scenario.hpp"
#include "capstack/tasks/frame_task.hpp"
#include "support/ratio_report.hpp"

#include <algorithm>
#include <chrono>
#include <vector>
#include <thread>

using namespace capstack;

namespace {

void runTicks(benchmark::State& state, bool ball, const char* scenario_file = "/models/reemh/scenario.json",
              bool broad_phase = true) {
  auto c = scenario::buildController(scenario::loadScenario(std::string(CAPSTACK_SOURCE_DIR) + scenario_file));
  c->collisions().setBroadPhase(broad_phase);
  if (ball) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Eigen::Vector3d(0.35, -0.3, 0.95);
    c->collisions().setObject("ball", geometry::Sphere{0.05}, X);
  }
  auto* left = dynamic_cast<tasks::FrameTask*>(c->stack().find("left_wrist"));
  auto* right = dynamic_cast<tasks::FrameTask*>(c->stack().find("right_wrist"));
  int k = 0;
  double solve = 0.0, distances = 0.0, active_rows = 0.0, evaluated = 0.0;
  long capped = 0;  // ticks whose solve ended at the iteration cap
  double iterations = 0.0;
  controller::MotionStats motion(c->model().a_max);
  std::vector<double> ticks;  // the controller's own timing of each tick [s]
  ticks.reserve(1 << 20);
  for (auto _ : state) {
    // Sine targets that sweep the hands across the chest, so collision rows come and go.
    const double t = (k++) * 0.002;
    left->setTargetPosition({0.3 + 0.1 * std::sin(0.7 * t), 0.1 - 0.35 * std::sin(0.5 * t), 1.1});
    right->setTargetPosition({0.3 + 0.1 * std::cos(0.7 * t), -0.1 + 0.35 * std::sin(0.5 * t), 1.05});
    const auto& rep = c->tick(0.002);
    if (ticks.size() < ticks.capacity()) ticks.push_back(rep.timing.total);
    solve += rep.timing.solve;
    distances += rep.timing.distances;
    active_rows += static_cast<double>(c->problem().levels[1].rows());
    evaluated += static_cast<double>(rep.pairs_evaluated);
    capped += c->solution().status == solver::Status::MaxIterations;
    iterations += rep.iterations;
    motion.observe(c->qdot(), 0.002);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["solve_us"] = 1e6 * solve / n;
  state.counters["distances_us"] = 1e6 * distances / n;
  state.counters["collision_rows"] = active_rows / n;
  state.counters["pairs"] = c->collisions().selfPairCount();
  state.counters["pairs_evaluated"] = evaluated / n;
  state.counters["capped"] = static_cast<double>(capped);
  state.counters["iterations"] = iterations / n;
  state.counters["max_qdd"] = motion.maxAcceleration();
  state.counters["qdd_over_a_max"] = motion.maxAccelerationRatio();
  state.counters["chatter_ticks"] = static_cast<double>(motion.chatterTicks());
  std::sort(ticks.begin(), ticks.end());
  if (!ticks.empty()) {
    state.counters["median_us"] = 1e6 * ticks[ticks.size() / 2];
    state.counters["p99_us"] = 1e6 * ticks[ticks.size() * 99 / 100];
  }
}

// The default stack with the full self-collision matrix (the goal's configuration).
void BM_Capstack_ControlTick(benchmark::State& state) { runTicks(state, false); }
// The same with a ball obstacle near the right hand: more active rows, degenerate vertices.
void BM_Capstack_ControlTickBall(benchmark::State& state) { runTicks(state, true); }
// The 32-joint humanoid: broad phase on (the default) and off.
void BM_Capstack_Humanoid32Tick(benchmark::State& state) { runTicks(state, false, "/tests/data/humanoid32/scenario.json"); }
void BM_Capstack_Humanoid32TickAllPairs(benchmark::State& state) {
  runTicks(state, false, "/tests/data/humanoid32/scenario.json", false);
}
BENCHMARK(BM_Capstack_ControlTick)->MinTime(2.0);
BENCHMARK(BM_Capstack_ControlTickBall)->MinTime(2.0);
BENCHMARK(BM_Capstack_Humanoid32Tick)->MinTime(2.0);
BENCHMARK(BM_Capstack_Humanoid32TickAllPairs)->MinTime(2.0);

}  // namespace

int main(int argc, char** argv) {
  return bench::runWithRatios(argc, argv, {{"BM_Capstack_Humanoid32Tick", "BM_Capstack_Humanoid32TickAllPairs"}}, {{"BM_Capstack_ControlTick", "thesis 100 Hz budget (10 ms)", 0.01},
                                                   {"BM_Capstack_ControlTick", "50 us goal", 50e-6},
                                                   {"BM_Capstack_ControlTickBall", "50 us goal", 50e-6},
                                                   {"BM_Capstack_Humanoid32Tick", "50 us goal", 50e-6}});
}
