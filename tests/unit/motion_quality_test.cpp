// Motion as a servo judges it, in the style of the thesis's chapter-6 experiments: the bundled
// robot at 500 Hz, and after every tick
//   - no joint's |q̈| = |q̇ₖ − q̇ₖ₋₁|/Δt above its a_max (+1e-9),
//   - every live pair at d − d_s ≥ −1 mm, with d recomputed here: a kinematics pass of its own on
//     the tick's configuration and a golden-section closest-point search (the distance from a point
//     moving along a segment to a convex set is convex), nothing from the controller's collision
//     cache or its kernels,
//   - and the chatter count: ticks in which some joint's q̇ reverses with |q̇| > 0.5 rad/s on both
//     sides.
// Each experiment prints its figures (docs/tasks.md quotes them) and writes a CSV artefact.
#include "capstack/kinematics/kinematics.hpp"
#include "demo_controller.hpp"
#include "exact_distance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>

using namespace capstack;
using nlohmann::json;

namespace {

constexpr double kDt = 0.002;  // 500 Hz
constexpr double kMarginTolerance = 1e-3;
constexpr double kChatterSpeed = 0.5;  // [rad/s]
constexpr double kHandRestSpeed = 0.01;  // [m/s]

Eigen::Isometry3d pose(const Eigen::Vector3d& p, double yaw = 0.0) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = p;
  X.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return X;
}

// --- Independent distances -------------------------------------------------------------------

double pointBox(const Eigen::Vector3d& p_W, const Eigen::Isometry3d& X_WB, const Eigen::Vector3d& size) {
  const Eigen::Vector3d p = X_WB.inverse() * p_W;
  const Eigen::Vector3d outside = (p.cwiseAbs() - size / 2).cwiseMax(0.0);
  return outside.norm();  // 0 inside: a segment reaching into the box is simply in contact
}

// min over the segment [a, b] of a convex f (70 golden-section steps: ~1e-15 of the segment).
template <class F>
double minAlongSegment(const Eigen::Vector3d& a, const Eigen::Vector3d& b, F f) {
  return static_cast<double>(test::minConvexOnUnit([&](test::LD s) { return f(Eigen::Vector3d(a + static_cast<double>(s) * (b - a))); }, 70));
}

using test::pointSegment;

// --- The monitor ------------------------------------------------------------------------------

class Monitor {
 public:
  explicit Monitor(const controller::Controller& c)
      : kin_(c.model()), prev_qdot_(Eigen::VectorXd::Zero(c.model().nq)), p0_(c.collisions().capsules().size()),
        p1_(p0_.size()) {}

  void observe(const controller::Controller& c, double t) {
    const auto& m = c.model();
    for (int i = 0; i < m.nq; ++i) {
      const double v = c.qdot()[i], v0 = prev_qdot_[i];
      const double accel = std::abs(v - v0) / kDt;
      if (accel > max_accel) max_accel = accel, max_accel_joint = m.q_names[static_cast<std::size_t>(i)];
      max_accel_excess = std::max(max_accel_excess, accel - m.a_max[i]);
    }
    bool reversal = false;
    for (int i = 0; i < m.nq; ++i)
      reversal = reversal || (c.qdot()[i] * prev_qdot_[i] < 0.0 && std::abs(c.qdot()[i]) > kChatterSpeed &&
                              std::abs(prev_qdot_[i]) > kChatterSpeed);
    chatter_ticks += reversal ? 1 : 0;
    prev_qdot_ = c.qdot();
    ++ticks;
    if (t >= rest_from) max_speed_at_rest = std::max(max_speed_at_rest, c.qdot().cwiseAbs().maxCoeff());

    // The capsules where the tick's configuration puts them, by a kinematics pass of our own.
    kinematics::forwardKinematics(m, kin_, c.tickConfiguration());
    const auto& cm = c.collisions();
    const auto& caps = cm.capsules();
    for (std::size_t k = 0; k < caps.size(); ++k) {
      const Eigen::Isometry3d& X = kin_.X_WL[static_cast<std::size_t>(caps[k].link)];
      p0_[k] = X * caps[k].a_L;
      p1_[k] = X * caps[k].b_L;
    }
    tick_margin = 1e9;
    for (int p = 0; p < cm.pairCount(); ++p) {
      if (!cm.isLive(p)) continue;
      const auto& pair = cm.pairs()[static_cast<std::size_t>(p)];
      const auto a = static_cast<std::size_t>(pair.a);
      const double d_s = cm.params(p).d_s;
      double d = 0.0;
      if (pair.isObjectPair()) {
        const auto& o = cm.objects()[static_cast<std::size_t>(pair.object)];
        d = objectDistance(p0_[a], p1_[a], o) - caps[a].radius;
      } else {
        const auto b = static_cast<std::size_t>(pair.b);
        // A lower bound first: most pairs are far apart.
        const double bound = (0.5 * (p0_[a] + p1_[a]) - 0.5 * (p0_[b] + p1_[b])).norm() - 0.5 * (p1_[a] - p0_[a]).norm() -
                             0.5 * (p1_[b] - p0_[b]).norm() - caps[a].radius - caps[b].radius;
        if (bound - d_s > 0.05) continue;
        d = minAlongSegment(p0_[a], p1_[a], [&](const Eigen::Vector3d& x) { return pointSegment(x, p0_[b], p1_[b]); }) -
            caps[a].radius - caps[b].radius;
      }
      tick_margin = std::min(tick_margin, d - d_s);
      if (d - d_s < min_margin) min_margin = d - d_s, worst_pair = pair.name, worst_time = t;
    }
  }

  void print(const char* what) const {
    std::printf("[motion] %s: min d - d_s %+.2f mm (%s, t = %.2f s), max |qdd| %.2f rad/s^2 (%s), chatter ticks %d of %d",
                what, min_margin * 1e3, worst_pair.c_str(), worst_time, max_accel, max_accel_joint.c_str(), chatter_ticks, ticks);
    if (max_speed_at_rest >= 0.0) std::printf(", max |qd| after %.1f s %.2e rad/s", rest_from, max_speed_at_rest);
    std::printf("\n");
  }

  void expectServoGrade() const {
    EXPECT_LE(max_accel_excess, 1e-9) << "largest |qdd| " << max_accel << " rad/s^2 (" << max_accel_joint << ")";
    EXPECT_GE(min_margin, -kMarginTolerance) << worst_pair << " at t = " << worst_time;
    EXPECT_EQ(chatter_ticks, 0);
  }

  double max_accel = 0.0, max_accel_excess = -1e9, min_margin = 1e9, tick_margin = 1e9, worst_time = 0.0;
  double rest_from = 1e9, max_speed_at_rest = -1.0;
  std::string max_accel_joint, worst_pair;
  int chatter_ticks = 0, ticks = 0;

 private:
  static double objectDistance(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const collision::Object& o) {
    if (const auto* s = std::get_if<geometry::Sphere>(&o.shape)) return pointSegment(o.X_WO.translation(), a, b) - s->radius;
    if (const auto* bx = std::get_if<geometry::Box>(&o.shape))
      return minAlongSegment(a, b, [&](const Eigen::Vector3d& x) { return pointBox(x, o.X_WO, bx->size); });
    const auto& cap = std::get<geometry::Capsule>(o.shape);
    const Eigen::Vector3d c0 = o.X_WO * Eigen::Vector3d(0, 0, -cap.length / 2), c1 = o.X_WO * Eigen::Vector3d(0, 0, cap.length / 2);
    return minAlongSegment(a, b, [&](const Eigen::Vector3d& x) { return pointSegment(x, c0, c1); }) - cap.radius;
  }

  kinematics::KinematicsData kin_;
  Eigen::VectorXd prev_qdot_;
  std::vector<Eigen::Vector3d> p0_, p1_;
};

// The independent distances agree with hand-computed cases (the monitor must be able to fail).
TEST(MotionQualityMonitor, IndependentDistances) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0);
  EXPECT_NEAR(minAlongSegment(a, b, [&](const Eigen::Vector3d& x) { return pointSegment(x, {0.5, 1, -1}, {0.5, 1, 1}); }), 1.0, 1e-9);
  EXPECT_NEAR(minAlongSegment(a, b, [&](const Eigen::Vector3d& x) { return pointSegment(x, {2, 0, 0}, {3, 0, 0}); }), 1.0, 1e-9);
  // A box of half-size 0.5 rotated 45° about z at (0.5, 2, 0): its nearest edge is 2 − 0.5·√2 away.
  EXPECT_NEAR(minAlongSegment(a, b, [&](const Eigen::Vector3d& x) { return pointBox(x, pose({0.5, 2, 0}, M_PI / 4), {1, 1, 1}); }),
              2.0 - 0.5 * std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(minAlongSegment(a, b, [&](const Eigen::Vector3d& x) { return pointBox(x, pose({0.5, 0.2, 0}), {1, 1, 1}); }), 0.0, 1e-12);
}

std::unique_ptr<controller::Controller> demo() { return scenario::buildController(test::demoScenario()); }

// Runs `ticks` ticks, calling drive(t) before each, observing after each.
template <class Drive>
void run(controller::Controller& c, Monitor& mon, double seconds, Drive drive, const std::string& csv_name) {
  std::ofstream csv(test::artifactPath(csv_name));
  csv << "t,min_margin,max_abs_qdot\n";
  for (int k = 0; k < static_cast<int>(std::lround(seconds / kDt)); ++k) {
    const double t = k * kDt;
    drive(t);
    c.tick(kDt);
    ASSERT_EQ(c.lastReport().status, solver::Status::Solved) << "t = " << t;
    mon.observe(c, t);
    if (k % 10 == 0) csv << t << "," << mon.tick_margin << "," << c.qdot().cwiseAbs().maxCoeff() << "\n";
  }
}

}  // namespace

// 1. Both wrist targets held inside the torso for 5 s (crossed: the left target is on the robot's
// right). The hands come to rest against the body. With the bundled stack the joints keep creeping
// (printed); with the stall hold on (docs/tasks.md, "Resting against a constraint") every |q̇| is
// below 1e-3 rad/s over the last 2 s (asserted). The goal is from 1 s on, which the approach
// itself rules out: the hands are still on their way to the body until ~2.2 s.
namespace {
void wristsHeldInsideTheTorso(bool stall_hold) {
  auto c = demo();
  if (stall_hold) test::enableStallHold(*c);
  auto& left = test::frameTask(*c, "left_wrist");
  auto& right = test::frameTask(*c, "right_wrist");
  left.setTargetPosition({0.0, -0.1, 1.23});
  right.setTargetPosition({0.0, 0.1, 1.23});
  Monitor mon(*c);
  mon.rest_from = 1.0;
  double hand_speed_last_second = 0.0, joint_speed_last_two_seconds = 0.0, moving_until = 0.0;
  Eigen::Vector3d prev_left = left.current().translation(), prev_right = right.current().translation();
  run(*c, mon, 5.0, [&](double t) {
    const Eigen::Vector3d pl = left.current().translation(), pr = right.current().translation();
    const double joint_speed = c->qdot().cwiseAbs().maxCoeff();  // the command of the tick before t
    if (joint_speed >= 1e-3) moving_until = t;
    if (t >= 3.0) joint_speed_last_two_seconds = std::max(joint_speed_last_two_seconds, joint_speed);
    if (t >= 4.0) hand_speed_last_second = std::max({hand_speed_last_second, (pl - prev_left).norm() / kDt, (pr - prev_right).norm() / kDt});
    prev_left = pl, prev_right = pr;
  }, stall_hold ? "motion_wrists_inside_torso_stall_hold.csv" : "motion_wrists_inside_torso.csv");
  mon.print(stall_hold ? "wrists held inside the torso, 5 s, stall hold on" : "wrists held inside the torso, 5 s");
  std::printf("[motion]   at rest (every |qd| < 1e-3 rad/s) from t = %.2f s; last 2 s: joints at most %.2e rad/s; "
              "last second: hands at most %.3f mm/s\n", moving_until, joint_speed_last_two_seconds, hand_speed_last_second * 1e3);
  mon.expectServoGrade();
  if (stall_hold) {
    EXPECT_LT(joint_speed_last_two_seconds, 1e-3) << "the joints rest against the body";
  }
  EXPECT_LT(hand_speed_last_second, kHandRestSpeed) << "the hands rest against the body";
  EXPECT_LT(mon.min_margin, 0.01) << "the targets must press the arms against the body";
}
}  // namespace

TEST(MotionQuality, WristsHeldInsideTheTorso) { wristsHeldInsideTheTorso(false); }
TEST(MotionQuality, WristsHeldInsideTheTorsoRestWithTheStallHold) { wristsHeldInsideTheTorso(true); }

// 2. The wrists driven into each other, each target beyond the other hand.
TEST(MotionQuality, WristsDrivenIntoEachOther) {
  auto c = demo();
  auto& left = test::frameTask(*c, "left_wrist");
  auto& right = test::frameTask(*c, "right_wrist");
  Monitor mon(*c);
  run(*c, mon, 5.0, [&](double t) {
    // Towards each other in front of the chest, then held crossed.
    const double s = std::min(1.0, t / 1.5);
    left.setTargetPosition({0.40, 0.25 - 0.45 * s, 1.10});
    right.setTargetPosition({0.40, -0.25 + 0.45 * s, 1.10});
  }, "motion_wrists_into_each_other.csv");
  mon.print("wrists driven into each other, 5 s");
  mon.expectServoGrade();
  EXPECT_LT(mon.min_margin, 0.01) << "the hands must actually meet";
}

// 3. A wrist driven through a static obstacle: the box the issue measured (0.2 m behind it with a
// feed-forward velocity of 1 m/s), a sphere and a capsule.
TEST(MotionQuality, WristDrivenThroughStaticObstacles) {
  struct Case {
    const char* name;
    geometry::Shape shape;
    Eigen::Isometry3d X;
  };
  const Case cases[] = {
      {"box", geometry::Box{{0.1, 0.3, 0.3}}, pose({0.7637, 0.3583, 1.0895}, M_PI / 4)},
      {"sphere", geometry::Sphere{0.08}, pose({0.76, 0.36, 1.05})},
      {"capsule", geometry::Capsule{0.05, 0.4}, pose({0.76, 0.36, 1.05})},
  };
  for (const Case& cs : cases) {
    auto c = demo();
    auto& left = test::frameTask(*c, "left_wrist");
    c->collisions().setObject("obstacle", cs.shape, cs.X);
    const Eigen::Vector3d behind = cs.X.translation() + Eigen::Vector3d(0.2, 0.0, 0.0);
    Monitor mon(*c);
    run(*c, mon, 4.0, [&](double) { left.setTargetPosition(behind, Eigen::Vector3d(1.0, 0.0, 0.0)); },
        std::string("motion_through_") + cs.name + ".csv");
    mon.print((std::string("left wrist through a static ") + cs.name + ", 4 s").c_str());
    mon.expectServoGrade();
    EXPECT_LT(mon.min_margin, 0.01) << cs.name << ": the wrist must actually press against the obstacle";
  }
}

// 4. A sphere moving towards the right arm at 0.3 and 0.5 m/s; it stops 5 cm past where the
// resting wrist was, so the arm has to get out of its way and stay out.
TEST(MotionQuality, SphereMovingTowardsTheArm) {
  for (const double speed : {0.3, 0.5}) {
    auto c = demo();
    auto& right = test::frameTask(*c, "right_wrist");
    c->tick(kDt);
    const Eigen::Vector3d rest = right.current().translation();
    right.setTargetPosition(rest);
    const Eigen::Vector3d from = rest + Eigen::Vector3d(0.0, -0.6, 0.0), stop = rest + Eigen::Vector3d(0.0, 0.05, 0.0);
    Monitor mon(*c);
    run(*c, mon, 4.0, [&](double t) {
      const double travel = std::min(speed * t, (stop - from).norm());
      const bool moving = speed * t < (stop - from).norm();
      c->collisions().setObject("ball", geometry::Sphere{0.05}, pose(from + travel * Eigen::Vector3d::UnitY()),
                                moving ? Eigen::Vector3d(0.0, speed, 0.0) : Eigen::Vector3d::Zero());
    }, "motion_moving_sphere_" + std::to_string(static_cast<int>(speed * 10)) + ".csv");
    char what[64];
    std::snprintf(what, sizeof what, "sphere at %.1f m/s towards the right arm", speed);
    mon.print(what);
    mon.expectServoGrade();
    EXPECT_LT(mon.min_margin, 0.05) << "the ball must actually come close";
  }
}

// 5. 60 s of random targets for both wrists, a new pair every 1.5 s, many of them unreachable
// (beyond the arm's reach or inside the body).
TEST(MotionQuality, RandomTargetsIncludingUnreachable) {
  auto c = demo();
  auto& left = test::frameTask(*c, "left_wrist");
  auto& right = test::frameTask(*c, "right_wrist");
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> x(-0.3, 1.1), y(-0.9, 0.9), z(0.5, 1.9);
  Monitor mon(*c);
  run(*c, mon, 60.0, [&](double t) {
    if (std::fmod(t, 1.5) < 0.5 * kDt) {
      left.setTargetPosition({x(rng), y(rng), z(rng)});
      right.setTargetPosition({x(rng), y(rng), z(rng)});
    }
  }, "motion_random_targets.csv");
  mon.print("random targets, 60 s");
  mon.expectServoGrade();
}
