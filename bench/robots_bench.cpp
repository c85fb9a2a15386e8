// Bring your own robot (docs/robots.md, docs/benchmarks.md "Robots"):
//  - locked joints: the bundled robot with 80 extra finger joints (8 fingers of 10 joints on each
//    tool link) locked by robot.locked_joints, against the same URDF with them written as fixed
//    (the reference: ratio ~1 means locking costs nothing), and with them free (for scale);
//  - the control tick on each example robot: the bundled one (its scenario), and the Panda and
//    UR5 of ../shared/models/example-robot-data on the scenario capstack-init writes (skipped when
//    absent), the tips sweeping 0.1 m around their start;
//  - capsule fitting per robot (no cache), one call per repetition.
#include "capstack/collision/link_capsules.hpp"
#include "capstack/scenario/robot_init.hpp"
#include "capstack/scenario/scenario.hpp"
#include "capstack/tasks/frame_task.hpp"
#include "support/ratio_report.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

using namespace capstack;
using nlohmann::json;

namespace {

const std::string kSource = CAPSTACK_SOURCE_DIR;
const std::string kErd = kSource + "/../shared/models/example-robot-data";

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The bundled URDF with 2 x 8 fingers of 10 revolute (or fixed) joints on the tool links.
std::string withFingers(bool fixed, std::vector<std::string>& joint_names) {
  std::string urdf = readFile(kSource + "/models/reemh/reemh.urdf");
  std::string extra;
  for (const char* side : {"left", "right"})
    for (int f = 0; f < 8; ++f) {
      std::string parent = std::string("arm_") + side + "_tool_link";
      for (int k = 0; k < 10; ++k) {
        const std::string name = std::string(side) + "_finger" + std::to_string(f) + "_" + std::to_string(k);
        extra += "<link name=\"" + name + "_link\"/>\n<joint name=\"" + name + "_joint\" type=\"" + (fixed ? "fixed" : "revolute") +
                 "\"><parent link=\"" + parent + "\"/><child link=\"" + name + "_link\"/><origin xyz=\"0.01 0 0\"/>" +
                 "<axis xyz=\"0 1 0\"/><limit lower=\"-1\" upper=\"1\" velocity=\"2\" effort=\"1\"/></joint>\n";
        joint_names.push_back(name + "_joint");
        parent = name + "_link";
      }
    }
  urdf.insert(urdf.rfind("</robot>"), extra);
  return urdf;
}

std::unique_ptr<controller::Controller> fingersController(const std::string& variant) {
  std::vector<std::string> names;
  const std::string dir = std::filesystem::temp_directory_path().string() + "/capstack_bench_robots";
  std::filesystem::create_directories(dir);
  const std::string urdf = dir + "/fingers_" + variant + ".urdf";
  std::ofstream(urdf) << withFingers(variant == "fixed", names);
  json doc = json::parse(readFile(kSource + "/models/reemh/scenario.json"));
  doc["robot"]["urdf"] = urdf;
  doc.erase("perception");
  if (variant == "locked") {
    json locked = json::object();
    for (const auto& n : names) locked[n] = 0.1;
    doc["robot"]["locked_joints"] = locked;
  }
  return scenario::buildController(scenario::parseScenario(doc, kSource + "/models/reemh/scenario.json"));
}

// Tick with every position/pose task sweeping 0.1 m around its start; median and p99 counters.
void runTicks(benchmark::State& state, controller::Controller& c) {
  std::vector<std::pair<tasks::FrameTask*, Eigen::Vector3d>> driven;
  for (const auto& level : c.stack().levels())
    for (const auto& t : level)
      if (auto* f = dynamic_cast<tasks::FrameTask*>(t.get()); f && f->mode() != tasks::FrameTask::Mode::Orientation)
        driven.emplace_back(f, f->targetPosition());
  std::vector<double> ticks;
  ticks.reserve(1 << 20);
  int k = 0;
  for (auto _ : state) {
    const double t = (k++) * 0.002;
    for (std::size_t i = 0; i < driven.size(); ++i) {
      const double p = 1.3 * static_cast<double>(i);
      driven[i].first->setTargetPosition(driven[i].second +
                                         0.1 * Eigen::Vector3d(std::sin(0.7 * t + p), std::sin(0.5 * t + p), 0.5 * std::sin(0.3 * t)));
    }
    const auto start = std::chrono::steady_clock::now();
    c.tick(0.002);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (ticks.size() < ticks.capacity()) ticks.push_back(dt);
  }
  std::sort(ticks.begin(), ticks.end());
  if (!ticks.empty()) {
    state.counters["median_us"] = 1e6 * ticks[ticks.size() / 2];
    state.counters["p99_us"] = 1e6 * ticks[ticks.size() * 99 / 100];
  }
  state.counters["nq"] = c.model().nq;
}

void BM_Fingers80Locked(benchmark::State& state) {
  auto c = fingersController("locked");
  runTicks(state, *c);
}
void BM_Fingers80Fixed(benchmark::State& state) {
  auto c = fingersController("fixed");
  runTicks(state, *c);
}
void BM_Fingers80Free(benchmark::State& state) {
  auto c = fingersController("free");
  runTicks(state, *c);
}
BENCHMARK(BM_Fingers80Locked)->MinTime(1.0);
BENCHMARK(BM_Fingers80Fixed)->MinTime(1.0);
BENCHMARK(BM_Fingers80Free)->MinTime(1.0);

void BM_TickBundled(benchmark::State& state) {
  auto c = scenario::buildController(scenario::loadScenario(kSource + "/models/reemh/scenario.json"));
  runTicks(state, *c);
}
BENCHMARK(BM_TickBundled)->MinTime(1.0);

std::unique_ptr<controller::Controller> initController(const std::string& urdf, const std::string& srdf) {
  scenario::InitOptions o;
  o.srdf = kErd + "/" + srdf;
  o.packages = {{"example-robot-data", kErd}};
  const auto made = scenario::initScenario(kErd + "/" + urdf, o);
  return scenario::buildController(scenario::parseScenario(made.scenario, kErd + "/generated.scenario.json"));
}

void tickShared(benchmark::State& state, const char* urdf, const char* srdf) {
  if (!std::filesystem::is_directory(kErd)) {
    state.SkipWithError("../shared/models/example-robot-data is absent");
    for (auto _ : state) {
    }
    return;
  }
  auto c = initController(urdf, srdf);
  runTicks(state, *c);
}
void BM_TickPanda(benchmark::State& state) {
  tickShared(state, "robots/panda_description/urdf/panda.urdf", "robots/panda_description/srdf/panda.srdf");
}
void BM_TickUr5(benchmark::State& state) { tickShared(state, "robots/ur_description/urdf/ur5_robot.urdf", "robots/ur_description/srdf/ur5.srdf"); }
BENCHMARK(BM_TickPanda)->MinTime(1.0);
BENCHMARK(BM_TickUr5)->MinTime(1.0);

void fit(benchmark::State& state, const char* urdf) {
  if (!std::filesystem::is_directory(kErd)) {
    state.SkipWithError("../shared/models/example-robot-data is absent");
    for (auto _ : state) {
    }
    return;
  }
  const model::RobotModel m = model::loadUrdfFile(kErd + "/" + urdf, {{"example-robot-data", kErd}});
  collision::DeriveOptions o;  // cache_dir empty: every mesh fitted
  std::size_t capsules = 0;
  for (auto _ : state) capsules = collision::capsulesFromCollisionGeometry(m, o).capsules.size();
  state.counters["capsules"] = static_cast<double>(capsules);
}
void BM_FitPanda(benchmark::State& state) { fit(state, "robots/panda_description/urdf/panda.urdf"); }
void BM_FitUr5(benchmark::State& state) { fit(state, "robots/ur_description/urdf/ur5_robot.urdf"); }
BENCHMARK(BM_FitPanda)->Iterations(1)->Repetitions(3)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitUr5)->Iterations(1)->Repetitions(3)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  return bench::runWithRatios(argc, argv, {{"BM_Fingers80Locked", "BM_Fingers80Fixed"}, {"BM_Fingers80Free", "BM_Fingers80Fixed"}},
                              {{"BM_TickBundled", "the 2 ms control period", 0.002},
                               {"BM_TickPanda", "the 2 ms control period", 0.002},
                               {"BM_TickUr5", "the 2 ms control period", 0.002}});
}
