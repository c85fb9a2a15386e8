// capstack-demo: loads a scenario and runs the controller headless on sine wrist targets that
// sweep through the body, printing what it computes — tick times, the smallest margin, and the
// motion as a servo would judge it (largest joint acceleration, chatter ticks). A quick
// end-to-end check of the core.
//   capstack-demo <scenario.json> [seconds] [rate_hz]
#include "capstack/controller/motion_stats.hpp"
#include "capstack/scenario/scenario.hpp"
#include "capstack/tasks/frame_task.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <string>
#include <vector>

using namespace capstack;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s <scenario.json> [seconds=10] [rate_hz=500]\n", argv[0]);
    return 2;
  }
  try {
    const scenario::Scenario s = scenario::loadScenario(argv[1]);
    const double seconds = argc > 2 ? std::stod(argv[2]) : 10.0;
    const double rate = argc > 3 ? std::stod(argv[3]) : 500.0;
    auto c = scenario::buildController(s);
    const auto& cm = c->collisions();
    std::printf("scenario %s: robot '%s', %d joints, %zu links, %zu capsules, %d self pairs, %d object slots\n",
                s.name.c_str(), s.model.name.c_str(), s.model.nq, s.model.links.size(), cm.capsules().size(),
                cm.selfPairCount(), static_cast<int>(cm.objects().size()));
    for (int l = 0; l < c->stack().levelCount(); ++l)
      for (const auto& t : c->stack().level(l)) std::printf("  level %d: %s (%s)\n", l, t->name().c_str(), t->kind());

    auto* left = dynamic_cast<tasks::FrameTask*>(c->stack().find("left_wrist"));
    auto* right = dynamic_cast<tasks::FrameTask*>(c->stack().find("right_wrist"));
    const double dt = 1.0 / rate;
    const int ticks = static_cast<int>(seconds * rate);
    double min_margin = std::numeric_limits<double>::infinity(), max_tick = 0.0;
    controller::MotionStats motion(c->model().a_max);
    std::vector<double> tick_us;
    tick_us.reserve(static_cast<std::size_t>(ticks));
    for (int k = 0; k < ticks; ++k) {
      const double t = k * dt;
      // Both wrists sweep across the chest and back: the shortest path goes through the torso.
      if (left) left->setTargetPosition({0.25 + 0.1 * std::sin(0.7 * t), -0.1 + 0.35 * std::sin(0.5 * t), 1.1 + 0.1 * std::sin(0.3 * t)});
      if (right) right->setTargetPosition({0.25 + 0.1 * std::cos(0.7 * t), 0.1 - 0.35 * std::sin(0.5 * t), 1.1 + 0.1 * std::cos(0.3 * t)});
      const auto& rep = c->tick(dt);
      for (int p = 0; p < cm.selfPairCount(); ++p) {
        const auto& r = cm.result(p);
        if (r.evaluated && !r.culled) min_margin = std::min(min_margin, r.distance - cm.params(p).d_s);
      }
      motion.observe(c->qdot(), dt);
      tick_us.push_back(rep.timing.total * 1e6);
      max_tick = std::max(max_tick, rep.timing.total);
    }
    std::sort(tick_us.begin(), tick_us.end());
    std::printf("ran %d ticks at %.0f Hz: tick median %.1f us, p99 %.1f us, max %.1f us\n", ticks, rate,
                tick_us[tick_us.size() / 2], tick_us[tick_us.size() * 99 / 100], max_tick * 1e6);
    if (std::isfinite(min_margin)) std::printf("smallest self-collision margin d - d_s over the run: %.4f m\n", min_margin);
    else std::printf("smallest self-collision margin d - d_s over the run: none (no pair came within its d_i)\n");
    const int joint = motion.maxAccelerationJoint();
    std::printf("motion: largest |qdd| %.2f rad/s^2 (%s, %.2f x its a_max), chatter ticks %llu of %llu "
                "(a joint reversing with |qd| > 0.5 rad/s on both sides)\n",
                motion.maxAcceleration(), joint >= 0 ? c->model().q_names[static_cast<std::size_t>(joint)].c_str() : "-",
                motion.maxAccelerationRatio(), static_cast<unsigned long long>(motion.chatterTicks()),
                static_cast<unsigned long long>(motion.ticks()));
    if (left) std::printf("left wrist error at the end: %.4f m\n", left->error());
    if (right) std::printf("right wrist error at the end: %.4f m\n", right->error());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "capstack-demo: %s\n", e.what());
    return 1;
  }
}
