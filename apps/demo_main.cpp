// capstack-demo: loads a scenario (or generates one from a URDF, as capstack-server --urdf) and
// runs the controller headless, driving every frame task of the stack on a sweep relative to the
// task's start pose, part of it towards the robot's root so that the arm comes near its own body.
// Prints tick times, the smallest self-collision margin over the pairs evaluated (or that none
// was), the largest joint-limit overshoot, non-finite values, the motion as a servo would judge it
// and each task's tracking error. Exit status 1 when a check fails (non-finite q or q̇, a joint
// outside its limits by more than 1e-6).
//   capstack-demo <scenario.json> [seconds] [rate_hz]
//   capstack-demo --urdf ROBOT.urdf [--srdf FILE] [--tips L,L] [--reach F] [seconds] [rate_hz]
#include "capstack/controller/motion_stats.hpp"
#include "capstack/scenario/robot_init.hpp"
#include "capstack/scenario/scenario.hpp"
#include "capstack/tasks/frame_task.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

using namespace capstack;

namespace {

int usage(const char* argv0) {
  std::fprintf(stderr,
               "usage: %s <scenario.json> [seconds=10] [rate_hz=500] [--reach F]\n"
               "       %s --urdf ROBOT.urdf [--srdf FILE] [--tips LINK,LINK] [--reach F] [seconds] [rate_hz]\n"
               "  --reach F   sweep amplitude as a fraction of each tip's start distance to the root (default 0.4)\n",
               argv0, argv0);
  return 2;
}

struct Driven {
  tasks::FrameTask* task;
  Eigen::Vector3d start, inward, across;  // start position; unit directions of the sweep
  double amplitude;
  double error_sum = 0.0, error_max = 0.0;
};

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_file, urdf;
  scenario::InitOptions init;
  std::vector<std::string> positional;
  double reach = 0.4;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "capstack-demo: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--urdf") urdf = value();
    else if (a == "--srdf") init.srdf = value();
    else if (a == "--tips") {
      const std::string v = value();
      for (std::size_t at = 0; at <= v.size();) {
        const std::size_t comma = std::min(v.find(',', at), v.size());
        init.tips.push_back(v.substr(at, comma - at));
        at = comma + 1;
      }
    } else if (a == "--reach") reach = std::atof(value().c_str());
    else if (a == "-h" || a == "--help" || (a.size() > 1 && a[0] == '-' && !std::isdigit(static_cast<unsigned char>(a[1]))))
      return usage(argv[0]);
    else positional.push_back(a);
  }
  if (urdf.empty()) {
    if (positional.empty()) return usage(argv[0]);
    scenario_file = positional.front();
    positional.erase(positional.begin());
  }
  if (positional.size() > 2 || !(reach >= 0.0 && reach <= 1.0)) return usage(argv[0]);
  try {
    scenario::Scenario s;
    if (urdf.empty()) {
      s = scenario::loadScenario(scenario_file);
    } else {
      const scenario::InitResult made = scenario::initScenario(urdf, init);
      s = scenario::parseScenario(made.scenario, urdf + " (generated scenario)");
    }
    const double seconds = !positional.empty() ? std::stod(positional[0]) : 10.0;
    const double rate = positional.size() > 1 ? std::stod(positional[1]) : 500.0;
    if (!(seconds > 0.0) || !(rate > 0.0)) return usage(argv[0]);
    auto c = scenario::buildController(s);
    const auto& cm = c->collisions();
    const model::RobotModel& m = c->model();
    std::printf("scenario %s: robot '%s', %d joints, %zu links, %zu capsules, %d self pairs, %d object slots\n", s.name.c_str(),
                m.name.c_str(), m.nq, m.links.size(), cm.capsules().size(), cm.selfPairCount(), static_cast<int>(cm.objects().size()));
    for (const auto& n : s.notes) std::printf("  %s%s\n", n.starts_with("warning: ") ? "" : "note: ", n.c_str());
    std::vector<Driven> driven;
    for (int l = 0; l < c->stack().levelCount(); ++l)
      for (const auto& t : c->stack().level(l)) {
        std::printf("  level %d: %s (%s)\n", l, t->name().c_str(), t->kind());
        auto* f = dynamic_cast<tasks::FrameTask*>(t.get());
        if (f == nullptr || f->mode() == tasks::FrameTask::Mode::Orientation) continue;
        // Sweep from the start position towards the root (horizontally) and across.
        const Eigen::Vector3d start = f->targetPosition();
        Eigen::Vector3d to_root = c->kinematics().X_WL[0].translation() - start;
        to_root.z() = 0.0;
        const double d = to_root.norm();
        const Eigen::Vector3d inward = d > 1e-3 ? Eigen::Vector3d(to_root / d) : Eigen::Vector3d::UnitX();
        const Eigen::Vector3d across = Eigen::Vector3d::UnitZ().cross(inward).normalized();
        const double span = (start - c->kinematics().X_WL[0].translation()).norm();
        driven.push_back({f, start, inward, across, reach * std::max(span, 0.1)});
      }
    if (driven.empty()) std::printf("no position or pose task on the stack: the robot holds its home\n");
    for (const auto& dv : driven)
      std::printf("  driving '%s' on link '%s': sweep %.3f m from its start pose\n", dv.task->name().c_str(),
                  m.links[static_cast<std::size_t>(dv.task->link())].name.c_str(), dv.amplitude);

    const double dt = 1.0 / rate;
    const int ticks = std::max(1, static_cast<int>(seconds * rate));
    double min_margin = std::numeric_limits<double>::infinity();
    std::string min_pair;
    long long evaluated = 0;
    double max_tick = 0.0, limit_over = 0.0;
    int limit_joint = -1;
    long long nonfinite_ticks = 0;
    controller::MotionStats motion(m.a_max);
    std::vector<double> tick_us;
    tick_us.reserve(static_cast<std::size_t>(ticks));
    for (int k = 0; k < ticks; ++k) {
      const double t = k * dt;
      for (std::size_t i = 0; i < driven.size(); ++i) {
        const Driven& dv = driven[i];
        const double phase = static_cast<double>(i) * 1.3;  // the tips do not move in lockstep
        const double in = 0.5 * (1.0 - std::cos(0.6 * t + phase));  // 0 .. 1: from the start towards the root
        const Eigen::Vector3d offset = dv.amplitude * (in * dv.inward + 0.5 * std::sin(0.45 * t + phase) * dv.across +
                                                       0.3 * std::sin(0.3 * t) * Eigen::Vector3d::UnitZ());
        dv.task->setTargetPosition(dv.start + offset);
      }
      const auto& rep = c->tick(dt);
      for (int p = 0; p < cm.selfPairCount(); ++p) {
        const auto& r = cm.result(p);
        if (!r.evaluated || r.culled) continue;
        ++evaluated;
        if (r.distance - cm.params(p).d_s < min_margin) {
          min_margin = r.distance - cm.params(p).d_s;
          min_pair = cm.pairs()[static_cast<std::size_t>(p)].name;
        }
      }
      const Eigen::VectorXd& q = c->q();
      if (!q.allFinite() || !c->qdot().allFinite()) ++nonfinite_ticks;
      for (int i = 0; i < m.nq; ++i) {
        const double over = std::max(q[i] - m.q_upper[i], m.q_lower[i] - q[i]);
        if (over > limit_over) {
          limit_over = over;
          limit_joint = i;
        }
      }
      for (auto& dv : driven) {
        const double e = (dv.task->targetPosition() - dv.task->current().translation()).norm();
        dv.error_sum += e;
        dv.error_max = std::max(dv.error_max, e);
      }
      motion.observe(c->qdot(), dt);
      tick_us.push_back(rep.timing.total * 1e6);
      max_tick = std::max(max_tick, rep.timing.total);
    }
    std::sort(tick_us.begin(), tick_us.end());
    std::printf("ran %d ticks at %.0f Hz: tick median %.1f us, p99 %.1f us, max %.1f us\n", ticks, rate, tick_us[tick_us.size() / 2],
                tick_us[tick_us.size() * 99 / 100], max_tick * 1e6);
    if (evaluated > 0)
      std::printf("smallest self-collision margin d - d_s: %.4f m (%s), over %lld pair evaluations\n", min_margin, min_pair.c_str(), evaluated);
    else
      std::printf("self-collision margin: none evaluated (%d self pairs; none came within its d_i)\n", cm.selfPairCount());
    if (limit_joint >= 0)
      std::printf("joint limits: largest overshoot %.2e (%s)\n", limit_over, m.q_names[static_cast<std::size_t>(limit_joint)].c_str());
    else
      std::printf("joint limits: every joint inside its limits on every tick\n");
    std::printf("non-finite q or qdot: %lld ticks\n", nonfinite_ticks);
    const int joint = motion.maxAccelerationJoint();
    std::printf("motion: largest |qdd| %.2f (%s, %.2f x its a_max), chatter ticks %llu of %llu "
                "(a joint reversing with |qd| > 0.5 on both sides)\n",
                motion.maxAcceleration(), joint >= 0 ? m.q_names[static_cast<std::size_t>(joint)].c_str() : "-",
                motion.maxAccelerationRatio(), static_cast<unsigned long long>(motion.chatterTicks()),
                static_cast<unsigned long long>(motion.ticks()));
    for (const auto& dv : driven)
      std::printf("task '%s': position error mean %.4f m, max %.4f m, at the end %.4f m\n", dv.task->name().c_str(),
                  dv.error_sum / ticks, dv.error_max, (dv.task->targetPosition() - dv.task->current().translation()).norm());
    const bool ok = nonfinite_ticks == 0 && limit_over <= 1e-6;
    std::printf("checks: %s\n", ok ? "passed" : "FAILED");
    return ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "capstack-demo: %s\n", e.what());
    return 1;
  }
}
