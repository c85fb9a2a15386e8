// Knese 2014, chapter 6, reproduced headless on the demo robot. Each test asserts the outcome and
// writes its figure as CSV into the test artefact directory (test::artifactPath).
#include "capstack/scenario/task_factory.hpp"
#include "capstack/tasks/collision_avoidance_task.hpp"
#include "demo_controller.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <random>

using namespace capstack;
using nlohmann::json;

namespace {

constexpr double kDt = 0.002;  // 500 Hz

// The thesis's stack for its external-obstacle experiments: joint limits, collision avoidance,
// the right wrist, posture (the left wrist is not on the stack).
std::unique_ptr<controller::Controller> rightArmController(double epsilon, bool object_velocity) {
  scenario::Scenario s = test::demoScenario();
  s.collision.object_defaults = {0.10, 0.25, epsilon, true};
  s.stack = json::array({json::array({{{"name", "joint_limits"}, {"type", "joint_limits"}}}),
                         json::array({{{"name", "collision"}, {"type", "collision"}, {"object_velocity", object_velocity}}}),
                         json::array({{{"name", "right_wrist"}, {"type", "position"}, {"link", "arm_right_tool_link"}, {"gain", 10}}}),
                         json::array({{{"name", "posture"}, {"type", "posture"}, {"gain", 1}, {"reference", "home"}}})});
  return scenario::buildController(s);
}

double minObjectDistance(const controller::Controller& c, const std::string& object) {
  double d = 1e9;
  const auto& m = c.collisions();
  for (const auto& cap : m.capsules()) {
    const int k = m.findPair(cap.name, object);
    if (k >= 0 && m.result(k).evaluated && !m.result(k).culled) d = std::min(d, m.result(k).distance);
  }
  return d;
}

Eigen::Isometry3d at(const Eigen::Vector3d& p) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = p;
  return X;
}

struct MovingObstacleRun {
  double min_distance = 1e9;
};

MovingObstacleRun movingObstacle(bool object_velocity, double speed) {
  auto c = rightArmController(10.0, object_velocity);
  auto& wrist = test::frameTask(*c, "right_wrist");
  c->tick(kDt);
  const Eigen::Vector3d rest = wrist.current().translation();
  wrist.setTargetPosition(rest);
  const double r = 0.05;
  // The ball comes from the robot's right at `speed`, straight at the resting wrist.
  Eigen::Vector3d ball = rest + Eigen::Vector3d(0.0, -0.6, 0.0);
  const Eigen::Vector3d v(0.0, speed, 0.0);
  MovingObstacleRun run;
  std::ofstream csv(test::artifactPath(std::string("thesis_fig6_11_moving_obstacle_") + (object_velocity ? "with" : "without") +
                                       "_velocity_term.csv"));
  csv << "t,distance,d_s\n";
  const int ticks = static_cast<int>(0.9 / speed / kDt);  // until the ball would be 0.3 m past the wrist
  for (int k = 0; k < ticks; ++k) {
    c->collisions().setObject("ball", geometry::Sphere{r}, at(ball), v);
    c->tick(kDt);
    const double d = minObjectDistance(*c, "ball");
    run.min_distance = std::min(run.min_distance, d);
    if (k % 10 == 0) csv << k * kDt << "," << d << ",0.1\n";
    ball += v * kDt;
  }
  return run;
}

}  // namespace

// 6.2.2 "Static object vs. moving arm" (Fig. 6.6–6.8): d_s = 0.1 m, ε = 1, k = 10.
TEST(ThesisExperiments, StaticObstacleMovingArm) {
  auto c = rightArmController(1.0, true);
  auto& wrist = test::frameTask(*c, "right_wrist");
  const Eigen::Vector3d centre(0.40, -0.25, 1.00);
  c->collisions().setObject("ball", geometry::Sphere{0.05}, at(centre));
  // The target sweeps through the ball's centre: left to right and back, 0.3 m each way.
  auto target = [&](double t) { return Eigen::Vector3d(0.40, -0.25 + 0.3 * std::cos(0.4 * t), 1.00); };
  wrist.setTargetPosition(target(0));
  for (int k = 0; k < 1000; ++k) c->tick(kDt);  // settle at the start
  double min_d = 1e9, final_error = 0.0, max_error = 0.0;
  std::ofstream csv(test::artifactPath("thesis_fig6_7_static_obstacle.csv"));
  csv << "t,distance,d_s,wrist_error,wrist_x,wrist_y,wrist_z\n";
  const int ticks = static_cast<int>(2 * M_PI / 0.4 / kDt);
  for (int k = 0; k < ticks; ++k) {
    const double t = k * kDt;
    wrist.setTargetPosition(target(t));
    c->tick(kDt);
    const double d = minObjectDistance(*c, "ball");
    min_d = std::min(min_d, d);
    max_error = std::max(max_error, wrist.error());
    if (k % 10 == 0) {
      const Eigen::Vector3d p = wrist.current().translation();
      csv << t << "," << d << ",0.1," << wrist.error() << "," << p.x() << "," << p.y() << "," << p.z() << "\n";
    }
  }
  for (int k = 0; k < 500; ++k) c->tick(kDt);  // back at the start, away from the ball
  final_error = wrist.error();
  std::printf("[figure 6.7] static obstacle: min distance %.4f m (d_s 0.1), max wrist error %.3f m, final %.4f m\n", min_d,
              max_error, final_error);
  EXPECT_GE(min_d, 0.1 - 1e-3);
  EXPECT_GT(max_error, 0.05) << "the ball must actually be in the way";
  EXPECT_LT(final_error, 5e-3) << "the wrist returns to its target once past the obstacle";
}

// 6.2.2 "Moving object vs. static arm" (Fig. 6.11): ε = 10, k = 10, obstacle at 0.2–0.5 m/s.
TEST(ThesisExperiments, MovingObstacleStaticArm) {
  for (const double speed : {0.2, 0.35, 0.5}) {
    const MovingObstacleRun without = movingObstacle(false, speed);
    const MovingObstacleRun with = movingObstacle(true, speed);
    std::printf("[figure 6.11] ball at %.2f m/s: min distance without velocity term %.4f m, with %.4f m (d_s 0.1)\n", speed,
                without.min_distance, with.min_distance);
    EXPECT_LT(without.min_distance, 0.1 - 2e-3) << "the pure damper lets a moving obstacle violate d_s (thesis: 13 %)";
    EXPECT_GE(with.min_distance, 0.1 - 2e-3) << "with the obstacle's velocity the violation stays under 2 mm";
  }
}

// 6.2.3 "Full collision matrix" (Fig. 6.18): both arms on randomised sine targets through the
// torso and head for 60 s; every pair stays above d_s − 1 mm and no joint leaves its limits.
TEST(ThesisExperiments, SelfCollisionFullMatrix) {
  auto c = scenario::buildController(test::demoScenario());
  auto& left = test::frameTask(*c, "left_wrist");
  auto& right = test::frameTask(*c, "right_wrist");
  std::mt19937 rng(2014);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  struct Sine { Eigen::Vector3d centre, amplitude, omega; };
  auto randomSine = [&](double side) {
    // Centres inside the body (lower torso, chest, head height), amplitudes that sweep across it.
    return Sine{Eigen::Vector3d(0.05 + 0.1 * u(rng), side * 0.1 * u(rng), 1.15 + 0.25 * u(rng)),
                Eigen::Vector3d(0.15 + 0.1 * u(rng), 0.3 + 0.1 * u(rng), 0.15 + 0.1 * u(rng)),
                Eigen::Vector3d(1.0 + 0.5 * u(rng), 1.3 + 0.5 * u(rng), 0.7 + 0.3 * u(rng))};
  };
  Sine sl = randomSine(1.0), sr = randomSine(-1.0);
  const auto& m = c->collisions();
  double min_margin = 1e9;
  std::string worst_pair;
  std::ofstream csv(test::artifactPath("thesis_fig6_18_full_collision_matrix.csv"));
  csv << "t,min_distance_minus_d_s,left_error,right_error\n";
  const int ticks = static_cast<int>(60.0 / kDt);
  for (int k = 0; k < ticks; ++k) {
    const double t = k * kDt;
    if (k % static_cast<int>(5.0 / kDt) == 0 && k > 0) {  // new random sines every 5 s
      sl = randomSine(1.0);
      sr = randomSine(-1.0);
    }
    auto eval = [t](const Sine& s, double phase) {
      return Eigen::Vector3d(s.centre.x() + s.amplitude.x() * std::sin(s.omega.x() * t + phase),
                             s.centre.y() + s.amplitude.y() * std::sin(s.omega.y() * t + phase),
                             s.centre.z() + s.amplitude.z() * std::sin(s.omega.z() * t + phase));
    };
    left.setTargetPosition(eval(sl, 0.0));
    right.setTargetPosition(eval(sr, 1.0));
    c->tick(kDt);
    double tick_margin = 1e9;
    for (int p = 0; p < m.selfPairCount(); ++p) {
      const auto& r = m.result(p);
      if (!r.evaluated || r.culled) continue;
      const double margin = r.distance - m.params(p).d_s;
      tick_margin = std::min(tick_margin, margin);
      if (margin < min_margin) {
        min_margin = margin;
        worst_pair = m.pairs()[static_cast<std::size_t>(p)].name;
      }
    }
    ASSERT_TRUE(((c->q() - c->model().q_upper).array() <= 1e-12).all()) << "t = " << t;
    ASSERT_TRUE(((c->q() - c->model().q_lower).array() >= -1e-12).all()) << "t = " << t;
    if (k % 25 == 0) csv << t << "," << tick_margin << "," << left.error() << "," << right.error() << "\n";
  }
  std::printf("[figure 6.18] 60 s, full collision matrix: smallest d - d_s %.4f m (pair %s)\n", min_margin, worst_pair.c_str());
  EXPECT_GE(min_margin, -1e-3);
  EXPECT_LT(min_margin, 0.02) << "the targets must actually drive the arms into the body";
}

// 6.2.1 (Fig. 6.3–6.4): the right arm moves around the torso from (−0.2, −0.3, 1.1) to
// (0.2, 0.3, 1.1); the witness points of every pair move continuously.
TEST(ThesisExperiments, ClosestPointContinuity) {
  auto c = scenario::buildController(test::demoScenario());
  auto& right = test::frameTask(*c, "right_wrist");
  const Eigen::Vector3d from(-0.2, -0.3, 1.1), to(0.2, 0.3, 1.1);
  right.setTargetPosition(from);
  for (int k = 0; k < 2000; ++k) c->tick(kDt);
  const auto& m = c->collisions();
  std::vector<Eigen::Vector3d> prev_a(static_cast<std::size_t>(m.selfPairCount())), prev_b(prev_a.size());
  std::vector<char> had(prev_a.size(), 0);
  double max_jump = 0.0;
  int near_parallel_ticks = 0;
  constexpr double kNearParallel = 0.05;  // sine of the angle between the centre lines
  std::ofstream csv(test::artifactPath("thesis_fig6_4_closest_points.csv"));
  csv << "t,pair,a_x,a_y,a_z,b_x,b_y,b_z\n";
  const double duration = 4.0;
  for (int k = 0; k < static_cast<int>(duration / kDt); ++k) {
    const double s = std::min(1.0, k * kDt / (duration - 1.0));
    right.setTargetPosition(from + (0.5 - 0.5 * std::cos(M_PI * s)) * (to - from));
    c->tick(kDt);
    for (int p = 0; p < m.selfPairCount(); ++p) {
      const auto& r = m.result(p);
      const std::size_t i = static_cast<std::size_t>(p);
      if (!r.evaluated || r.culled) {
        had[i] = 0;
        continue;
      }
      const auto& name = m.pairs()[i].name;
      if (name.find("arm_right_5") != std::string::npos && k % 10 == 0)
        csv << k * kDt << "," << name << "," << r.p_WA.x() << "," << r.p_WA.y() << "," << r.p_WA.z() << "," << r.p_WB.x() << ","
            << r.p_WB.y() << "," << r.p_WB.z() << "\n";
      if (had[i] != 0) {
        const double jump = std::max((r.p_WA - prev_a[i]).norm(), (r.p_WB - prev_b[i]).norm());
        // Near-parallel centre lines have a genuinely discontinuous closest point (it switches
        // ends as the angle passes through zero); the thesis excludes them too.
        const auto& pr = m.pairs()[i];
        const Eigen::Vector3d da = (m.segmentEnd(pr.a) - m.segmentStart(pr.a)).normalized();
        const Eigen::Vector3d db = (m.segmentEnd(pr.b) - m.segmentStart(pr.b)).normalized();
        if (da.cross(db).norm() < kNearParallel) ++near_parallel_ticks;
        else max_jump = std::max(max_jump, jump);
      }
      prev_a[i] = r.p_WA;
      prev_b[i] = r.p_WB;
      had[i] = 1;
    }
  }
  std::printf("[figure 6.4] largest witness-point step between two ticks: %.2f mm (%d pair-ticks within 3 deg of parallel excluded)\n",
              max_jump * 1e3, near_parallel_ticks);
  EXPECT_LT(max_jump, 0.005) << "no closest point jumps by more than 5 mm in one 2 ms tick";
  EXPECT_GT(right.current().translation().y(), 0.2) << "the hand made it round the torso to the left side";
}

// 6.2.3 "Left arm vs. right arm" (Fig. 6.20–6.21): counter-directional targets; the arm whose
// task has the higher priority keeps the smaller mean error, for both orders.
TEST(ThesisExperiments, PrioritiesBetweenTheArms) {
  for (const bool right_first : {true, false}) {
    auto c = scenario::buildController(test::demoScenario());
    if (right_first) c->stack().move("right_wrist", 2);
    auto& left = test::frameTask(*c, "left_wrist");
    auto& right = test::frameTask(*c, "right_wrist");
    double sum_left = 0.0, sum_right = 0.0;
    int n = 0;
    for (int k = 0; k < static_cast<int>(8.0 / kDt); ++k) {
      const double t = k * kDt;
      const double y = 0.3 * std::sin(0.8 * t);
      // The hands swap sides in front of the chest, each target passing through the other hand.
      left.setTargetPosition({0.38, 0.05 - y, 1.10});
      right.setTargetPosition({0.38, -0.05 + y, 1.10});
      c->tick(kDt);
      if (t > 1.0) {
        sum_left += left.error();
        sum_right += right.error();
        ++n;
      }
    }
    const double mean_left = sum_left / n, mean_right = sum_right / n;
    std::printf("[figure 6.%d] %s arm first: mean error left %.3f m, right %.3f m\n", right_first ? 20 : 21,
                right_first ? "right" : "left", mean_left, mean_right);
    if (right_first) EXPECT_LT(mean_right, mean_left);
    else EXPECT_LT(mean_left, mean_right);
    EXPECT_GT(std::max(mean_left, mean_right), 0.02) << "the arms must actually get in each other's way";
  }
}
