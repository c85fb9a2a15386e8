// The stack's run-time edits and the controller tick on the demo robot.
#include "capstack/controller/controller.hpp"
#include "capstack/controller/motion_stats.hpp"
#include "capstack/scenario/json_values.hpp"
#include "capstack/scenario/task_factory.hpp"
#include "capstack/tasks/joint_tasks.hpp"
#include "capstack/tasks/stall_hold.hpp"
#include "demo_controller.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

using namespace capstack;
using ::testing::HasSubstr;
using nlohmann::json;

namespace {

std::vector<std::vector<std::string>> names(const controller::Stack& s) {
  std::vector<std::vector<std::string>> out;
  for (const auto& l : s.levels()) {
    out.emplace_back();
    for (const auto& t : l) out.back().push_back(t->name());
  }
  return out;
}

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Stack, DefaultStackIsTheThesisStack) {
  auto c = scenario::buildController(test::demoScenario());
  using V = std::vector<std::vector<std::string>>;
  // "skeleton" (multi-point, skeleton teleoperation) adds no rows until a skeleton frame arrives.
  EXPECT_EQ(names(c->stack()), (V{{"joint_limits"}, {"collision"}, {"skeleton"}, {"left_wrist"}, {"right_wrist"}, {"posture"}}));
}

TEST(Stack, PushPopInsertMoveReplaceRemove) {
  auto c = scenario::buildController(test::demoScenario());
  auto& s = c->stack();
  using V = std::vector<std::vector<std::string>>;
  const auto v0 = s.version();
  s.push(scenario::makeTask({{"name", "gaze"}, {"type", "gaze"}, {"link", "head_2_link"}}, *c));
  EXPECT_EQ(s.levelOf("gaze"), 6);
  EXPECT_GT(s.version(), v0);
  EXPECT_EQ(s.pop()->name(), "gaze");
  s.insert(scenario::makeTask({{"name", "gaze"}, {"type", "gaze"}, {"link", "head_2_link"}}, *c), 3, true);
  EXPECT_EQ(names(s), (V{{"joint_limits"}, {"collision"}, {"skeleton"}, {"left_wrist", "gaze"}, {"right_wrist"}, {"posture"}}));
  s.move("right_wrist", 3);
  EXPECT_EQ(names(s), (V{{"joint_limits"}, {"collision"}, {"skeleton"}, {"right_wrist"}, {"left_wrist", "gaze"}, {"posture"}}));
  s.move("gaze", 0, true);
  EXPECT_EQ(s.levelOf("gaze"), 0);
  s.replace("gaze", scenario::makeTask({{"name", "look"}, {"type", "gaze"}, {"link", "head_2_link"}}, *c));
  EXPECT_EQ(s.levelOf("look"), 0);
  EXPECT_EQ(s.find("gaze"), nullptr);
  s.remove("look");
  EXPECT_EQ(names(s), (V{{"joint_limits"}, {"collision"}, {"skeleton"}, {"right_wrist"}, {"left_wrist"}, {"posture"}}));

  EXPECT_THAT(errorOf([&] { s.remove("nope"); }), HasSubstr("no task named 'nope'"));
  EXPECT_THAT(errorOf([&] { s.push(scenario::makeTask({{"name", "posture"}, {"type", "posture"}}, *c)); }),
              HasSubstr("'posture' is already on the stack"));
  EXPECT_THAT(errorOf([&] { s.move("posture", 9); }), HasSubstr("out of range"));
  EXPECT_EQ(names(s), (V{{"joint_limits"}, {"collision"}, {"skeleton"}, {"right_wrist"}, {"left_wrist"}, {"posture"}})) << "failed edits change nothing";
}

TEST(TaskFactory, SpecsAreValidatedWithClearErrors) {
  auto c = scenario::buildController(test::demoScenario());
  auto make = [&](const json& spec) { return errorOf([&] { scenario::makeTask(spec, *c); }); };
  EXPECT_THAT(make({{"name", "x"}, {"type", "warp"}}), HasSubstr("unknown type 'warp'"));
  EXPECT_THAT(make({{"name", "x"}, {"type", "position"}, {"link", "nope"}}), HasSubstr("unknown link 'nope'"));
  EXPECT_THAT(make({{"type", "position"}}), HasSubstr("needs a string \"name\""));
  EXPECT_THAT(make({{"name", "x"}, {"type", "position"}, {"link", "arm_left_tool_link"}, {"gain", -1}}), HasSubstr("gain: must be >= 0"));
  EXPECT_THAT(make({{"name", "x"}, {"type", "position"}, {"link", "arm_left_tool_link"}, {"target", {{"position", {1, 2}}}}}),
              HasSubstr("target.position: expected [x, y, z]"));
  EXPECT_THAT(make({{"name", "x"}, {"type", "posture"}, {"weights", {{"no_joint", 1}}}}), HasSubstr("unknown joint 'no_joint'"));
  EXPECT_THAT(make({{"name", "x"}, {"type", "position"}, {"link", "arm_left_tool_link"}, {"target", {{"orientation", {0, 0, 0, 1}}}}}),
              HasSubstr("a position task has no orientation target"));

  // An invalid update changes nothing, not even the valid fields beside the bad one.
  auto& left = test::frameTask(*c, "left_wrist");
  const Eigen::Vector3d before = left.targetPosition();
  EXPECT_THAT(errorOf([&] { scenario::updateTask(left, {{"gain", 3}, {"target", {{"position", {0, 0, "x"}}}}}, *c); }),
              HasSubstr("expected a number"));
  EXPECT_EQ(left.targetPosition(), before);
  EXPECT_DOUBLE_EQ(left.gain(), 10.0);
  scenario::updateTask(left, {{"gain", 3}, {"target", {{"position", {0.3, 0.2, 1.0}}}}}, *c);
  EXPECT_DOUBLE_EQ(left.gain(), 3.0);
  EXPECT_EQ(left.targetPosition(), Eigen::Vector3d(0.3, 0.2, 1.0));
  const json d = scenario::describeTask(left, c->model());
  EXPECT_EQ(d["type"], "position");
  EXPECT_EQ(d["link"], "arm_left_tool_link");
}

TEST(TaskFactory, UnknownFieldsAreErrorsNamingThePath) {
  auto c = scenario::buildController(test::demoScenario());
  auto make = [&](const json& spec) { return errorOf([&] { scenario::makeTask(spec, *c); }); };
  const json pos{{"name", "x"}, {"type", "position"}, {"link", "arm_left_tool_link"}};
  auto with = [](json j, const char* key, json v) { j[key] = std::move(v); return j; };
  EXPECT_THAT(make(with(pos, "gian", 5)), HasSubstr("task 'x'.gian: unknown field"));
  EXPECT_THAT(make(with(pos, "target", {{"positon", {0.3, 0.2, 1.0}}})), HasSubstr("task 'x'.target.positon: unknown field"));
  EXPECT_THAT(make(with(pos, "offset", {{"rotation", {0, 0, 0, 1}}})), HasSubstr("task 'x'.offset.rotation: unknown field"));
  EXPECT_THAT(make(with(pos, "axis", {1, 0, 0})), HasSubstr("task 'x'.axis: unknown field")) << "axis is a gaze field";
  EXPECT_THAT(make({{"name", "m"}, {"type", "multi_point"}, {"points", {{{"name", "p"}, {"link", "arm_left_7_link"}, {"wieght", 1}}}}}),
              HasSubstr("task 'm'.points.p.wieght: unknown field"));
  EXPECT_THAT(make({{"name", "x"}, {"type", "warp"}, {"link", "a"}}), HasSubstr("unknown type 'warp'")) << "the type first";
  EXPECT_EQ(make(with(pos, "max_speed", 0.5)), "") << "every documented field is still accepted";

  // Updates take the fields that can change; an unknown one changes nothing, not even the valid ones.
  auto& left = test::frameTask(*c, "left_wrist");
  const Eigen::Vector3d before = left.targetPosition();
  auto update = [&](const json& params) { return errorOf([&] { scenario::updateTask(left, params, *c, "params"); }); };
  EXPECT_THAT(update({{"gain", 3}, {"gian", 50}}), HasSubstr("params.gian: unknown field"));
  EXPECT_THAT(update({{"gain", 3}, {"target", {{"positon", {0.3, 0.2, 1.0}}}}}), HasSubstr("params.target.positon: unknown field"));
  EXPECT_THAT(update({{"link", "arm_right_tool_link"}}), HasSubstr("params.link: unknown field")) << "fixed at creation";
  EXPECT_DOUBLE_EQ(left.gain(), 10.0);
  EXPECT_EQ(left.targetPosition(), before);

  // The return value says whether anything changed.
  EXPECT_FALSE(scenario::updateTask(left, {{"gain", left.gain()}}, *c));
  EXPECT_FALSE(scenario::updateTask(left, json::object(), *c));
  EXPECT_FALSE(scenario::updateTask(left, {{"target", {{"position", scenario::toJson(before)}}}}, *c));
  EXPECT_TRUE(scenario::updateTask(left, {{"gain", 4}}, *c));
  EXPECT_TRUE(scenario::updateTask(left, {{"target", {{"position", {0.3, 0.2, 1.0}}}}}, *c));
  EXPECT_TRUE(scenario::updateTask(left, {{"target", {{"position", {0.3, 0.2, 1.0}}, {"velocity", {0.1, 0, 0}}}}}, *c));
  auto& posture = *c->stack().find("posture");
  scenario::updateTask(posture, {{"reference", "home"}, {"weights", {{"torso_1_joint", 2}}}}, *c);
  EXPECT_FALSE(scenario::updateTask(posture, {{"reference", "home"}, {"weights", {{"torso_1_joint", 2}}}}, *c))
      << "the second identical update is a no-op";
  EXPECT_TRUE(scenario::updateTask(posture, {{"weights", {{"torso_1_joint", 3}}}}, *c));

  // A typo in a scenario file names the file, the level and the field.
  scenario::Scenario s = test::demoScenario();
  s.stack[0][0]["velocity_scael"] = 1.0;
  std::string message;
  try {
    scenario::buildController(s);
  } catch (const model::ModelError& e) {
    message = e.what();
  }
  EXPECT_THAT(message, HasSubstr("models/reemh/scenario.json: stack[0]: task 'joint_limits'.velocity_scael: unknown field"));
}

TEST(Controller, ReachesAReachableTargetAndReportsTiming) {
  auto c = scenario::buildController(test::demoScenario());
  auto& left = test::frameTask(*c, "left_wrist");
  left.setTargetPosition({0.35, 0.3, 1.05});
  for (int i = 0; i < 1500; ++i) c->tick(0.002);
  EXPECT_LT(left.error(), 2e-3);
  const auto& rep = c->lastReport();
  EXPECT_EQ(rep.status, solver::Status::Solved);
  EXPECT_GT(rep.timing.total, 0.0);
  EXPECT_GE(rep.timing.total, rep.timing.solve);
  EXPECT_GT(rep.pairs_evaluated + rep.pairs_culled, 0u);
  ASSERT_EQ(c->solution().levels.size(), 6u);
  EXPECT_LT(c->solution().levels[3].residual_norm, 1e-3);
}

TEST(Controller, HoldStopsEveryJointWithinOneTick) {
  auto c = scenario::buildController(test::demoScenario());
  test::frameTask(*c, "left_wrist").setTargetPosition({0.4, 0.4, 1.3});
  for (int i = 0; i < 50; ++i) c->tick(0.002);
  ASSERT_GT(c->qdot().norm(), 0.1);
  const Eigen::VectorXd q = c->q();
  c->setHold(true);
  c->tick(0.002);
  EXPECT_EQ(c->qdot().norm(), 0.0);
  EXPECT_EQ(c->q(), q);
  EXPECT_TRUE(c->lastReport().held);
  c->setHold(false);
  c->tick(0.002);
  EXPECT_GT(c->qdot().norm(), 0.0);
}

TEST(Controller, BadInputIsRefusedAndJointsStayInLimits) {
  auto c = scenario::buildController(test::demoScenario());
  EXPECT_FALSE(c->setConfiguration(Eigen::VectorXd::Zero(3)));
  Eigen::VectorXd q = c->q();
  q[0] = std::nan("");
  EXPECT_FALSE(c->setConfiguration(q));
  q = Eigen::VectorXd::Constant(c->model().nq, 100.0);
  ASSERT_TRUE(c->setConfiguration(q));
  EXPECT_TRUE(((c->q() - c->model().q_upper).array() <= 0).all()) << "clamped into the limits";
  c->tick(std::nan(""));
  EXPECT_TRUE(c->lastReport().held);
  // A target far out of reach: the arm stretches, the joints stay within their limits.
  test::frameTask(*c, "right_wrist").setTargetPosition({3.0, -3.0, 3.0});
  for (int i = 0; i < 1000; ++i) {
    c->tick(0.002);
    ASSERT_TRUE(((c->q() - c->model().q_upper).array() <= 1e-12).all());
    ASSERT_TRUE(((c->q() - c->model().q_lower).array() >= -1e-12).all());
    ASSERT_TRUE(c->qdot().allFinite());
    ASSERT_TRUE((c->qdot().cwiseAbs() - c->model().v_max).maxCoeff() <= 1e-9) << "velocity clamp (eq. 5.5)";
  }
}

TEST(Controller, GazeTaskPointsTheHeadAtAnObject) {
  auto c = scenario::buildController(test::demoScenario());
  c->stack().insert(scenario::makeTask({{"name", "look"}, {"type", "gaze"}, {"link", "head_2_link"}, {"axis", {1, 0, 0}},
                                        {"target", {0.6, 0.4, 1.2}}}, *c), 2);
  for (int i = 0; i < 2000; ++i) c->tick(0.002);
  EXPECT_LT(c->stack().find("look")->error(), 1e-3) << "angle between the head's x axis and the object [rad]";
}

TEST(Controller, OrientationAndPoseTasksConverge) {
  auto c = scenario::buildController(test::demoScenario());
  c->stack().remove("left_wrist");
  c->stack().insert(scenario::makeTask({{"name", "left_pose"}, {"type", "pose"}, {"link", "arm_left_tool_link"}}, *c), 2);
  auto& pose = test::frameTask(*c, "left_pose");
  const Eigen::Quaterniond q_target = pose.targetOrientation() * Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()));
  pose.setTargetOrientation(q_target);
  pose.setTargetPosition(pose.targetPosition() + Eigen::Vector3d(0.1, 0.0, 0.1));
  for (int i = 0; i < 2000; ++i) c->tick(0.002);
  EXPECT_LT(pose.error(), 2e-3);
  EXPECT_LT(Eigen::Quaterniond(pose.current().linear()).angularDistance(q_target), 2e-3);
}

// Speed limits and the braking share are validated like every other field.
TEST(TaskFactory, MotionLimitsAreValidated) {
  auto c = scenario::buildController(test::demoScenario());
  auto make = [&](const json& spec) { return errorOf([&] { scenario::makeTask(spec, *c); }); };
  const json pos = {{"name", "x"}, {"type", "position"}, {"link", "arm_left_tool_link"}};
  json bad = pos;
  bad["max_speed"] = 0.0;
  EXPECT_THAT(make(bad), HasSubstr("max_speed: must be > 0"));
  bad = pos;
  bad["max_angular_speed"] = -1.0;
  EXPECT_THAT(make(bad), HasSubstr("max_angular_speed: must be > 0"));
  EXPECT_THAT(make({{"name", "x"}, {"type", "collision"}, {"braking_share", 1.5}}), HasSubstr("braking_share: must be in (0, 1]"));
  json good = pos;
  good["max_speed"] = 0.25;
  const auto t = scenario::makeTask(good, *c);
  EXPECT_DOUBLE_EQ(t->maxSpeed(), 0.25);
  EXPECT_DOUBLE_EQ(scenario::describeTask(*t, c->model())["max_speed"].get<double>(), 0.25);
  const auto col = scenario::makeTask({{"name", "x"}, {"type", "collision"}, {"braking_share", 0.3}}, *c);
  EXPECT_DOUBLE_EQ(scenario::describeTask(*col, c->model())["braking_share"].get<double>(), 0.3);
}

// robot.acceleration_limits: one number, or a default and per-joint values; errors name the field.
TEST(Scenario, AccelerationLimits) {
  json doc = json::parse(std::ifstream(test::sourcePath("models/reemh/scenario.json")));
  const std::string path = test::sourcePath("models/reemh/scenario.json");
  EXPECT_TRUE((scenario::parseScenario(doc, path).model.a_max.array() == model::kDefaultAcceleration).all());
  doc["robot"]["acceleration_limits"] = 12.5;
  EXPECT_TRUE((scenario::parseScenario(doc, path).model.a_max.array() == 12.5).all());
  doc["robot"]["acceleration_limits"] = {{"default", 15.0}, {"torso_1_joint", 4.0}};
  const auto m = scenario::parseScenario(doc, path).model;
  EXPECT_DOUBLE_EQ(m.a_max[m.qIndex("torso_1_joint")], 4.0);
  EXPECT_DOUBLE_EQ(m.a_max[m.qIndex("arm_left_1_joint")], 15.0);
  auto error = [&](const json& limits) {
    doc["robot"]["acceleration_limits"] = limits;
    try {
      scenario::parseScenario(doc, path);
    } catch (const model::ModelError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_THAT(error({{"no_joint", 3.0}}), HasSubstr("robot.acceleration_limits: unknown joint 'no_joint'"));
  EXPECT_THAT(error({{"torso_1_joint", -3.0}}), HasSubstr("robot.acceleration_limits.torso_1_joint: must be > 0"));
  EXPECT_THAT(error("fast"), HasSubstr("robot.acceleration_limits"));
}

// A posture reference far beyond a joint's upper limit, the joint at full speed towards it: with
// the last-line clamp switched off the joint still stops inside its limit, and no tick changes its
// velocity by more than a_max Δt (the braking bound keeps it viable).
TEST(JointLimits, BrakingBoundStopsBeforeTheLimitWithinTheAccelerationLimit) {
  scenario::Scenario s = test::demoScenario();
  s.stack = json::array({json::array({{{"name", "joint_limits"}, {"type", "joint_limits"}}}),
                         json::array({{{"name", "posture"}, {"type", "posture"}, {"gain", 50}}})});
  controller::ControllerOptions options;
  options.clamp_to_limits = false;
  auto c = scenario::buildController(s, options);
  const auto& m = c->model();
  const int j = m.qIndex("arm_left_1_joint");
  Eigen::VectorXd ref = c->q();
  ref[j] = m.q_upper[j] + 5.0;
  auto* posture = dynamic_cast<tasks::PostureTask*>(c->stack().find("posture"));
  ASSERT_NE(posture, nullptr);
  ASSERT_TRUE(posture->setReference(ref));
  constexpr double dt = 0.002;
  double prev = 0.0, top_speed = 0.0, worst_step = 0.0;
  for (int k = 0; k < 2000; ++k) {
    c->tick(dt);
    const double v = c->qdot()[j];
    top_speed = std::max(top_speed, v);
    worst_step = std::max(worst_step, std::abs(v - prev));
    prev = v;
    ASSERT_LE(c->q()[j], m.q_upper[j] + 1e-12) << "tick " << k;
  }
  EXPECT_NEAR(top_speed, m.v_max[j], 1e-9) << "the joint reached its velocity limit on the way";
  EXPECT_LE(worst_step, m.a_max[j] * dt + 1e-12);
  EXPECT_LT(std::abs(c->qdot()[j]), 1e-9) << "at rest at the limit";
  EXPECT_GT(c->q()[j], m.q_upper[j] - 1e-3);
}

// The tick's configuration is the one its kinematics describe; a measured configuration keeps the
// last command (the acceleration bounds start from it), a reset does not.
TEST(Controller, TickConfigurationAndMeasuredState) {
  auto c = scenario::buildController(test::demoScenario());
  auto& left = test::frameTask(*c, "left_wrist");
  left.setTargetPosition(left.current().translation() + Eigen::Vector3d(0.0, 0.0, 0.2));
  for (int k = 0; k < 50; ++k) c->tick(0.002);
  kinematics::KinematicsData kin(c->model());
  kinematics::forwardKinematics(c->model(), kin, c->tickConfiguration());
  for (std::size_t l = 0; l < kin.X_WL.size(); ++l) EXPECT_TRUE(kin.X_WL[l].isApprox(c->kinematics().X_WL[l], 1e-14));
  EXPECT_GT((c->q() - c->tickConfiguration()).norm(), 0.0) << "q() moved on by q̇ Δt";
  const Eigen::VectorXd qdot = c->qdot();
  ASSERT_GT(qdot.norm(), 0.1);
  EXPECT_TRUE(c->setMeasuredConfiguration(c->q()));
  EXPECT_EQ(c->qdot(), qdot);
  c->tick(0.002);
  EXPECT_LE((c->qdot() - qdot).cwiseAbs().maxCoeff(), model::kDefaultAcceleration * 0.002 + 1e-12);
  EXPECT_FALSE(c->setMeasuredConfiguration(Eigen::VectorXd::Constant(c->model().nq, NAN)));
  c->setConfiguration(c->q());
  EXPECT_EQ(c->qdot().norm(), 0.0);
}

// The servo's view of a command stream: the largest |q̈| and reversals above the threshold.
TEST(MotionStats, CountsChatterAndAcceleration) {
  controller::MotionStats stats(Eigen::VectorXd::Constant(2, 10.0));
  Eigen::VectorXd v(2);
  v << 1.0, 0.0;
  stats.observe(v, 0.01);  // from rest: 100 rad/s² on joint 0
  v << -1.0, 0.3;
  stats.observe(v, 0.01);  // a reversal above 0.5 rad/s on both sides: chatter
  v << -0.9, -0.3;
  stats.observe(v, 0.01);  // joint 1 reverses below the threshold: no chatter
  EXPECT_EQ(stats.ticks(), 3u);
  EXPECT_EQ(stats.chatterTicks(), 1u);
  EXPECT_DOUBLE_EQ(stats.maxAcceleration(), 200.0);
  EXPECT_EQ(stats.maxAccelerationJoint(), 0);
  EXPECT_DOUBLE_EQ(stats.maxAccelerationRatio(), 20.0);
}

// StallHold on its own: an error the task cannot reduce becomes an offset after `time`, a moved
// target releases it by the distance moved, held ticks and a moving task never count.
TEST(StallHold, OffsetAfterTheStallReleasedByTargetMotion) {
  const tasks::StallSettings s{0.005, 0.05};
  const double dt = 0.002, gain = 10.0;
  tasks::StallHold hold;
  Eigen::Vector3d e(0.1, 0.0, 0.0), e_ref;
  const Eigen::Vector3d still = Eigen::Vector3d::Zero();
  for (int k = 0; k < 24; ++k) hold.update(e, still, 0.0, gain, true, dt, s, e_ref);
  EXPECT_FALSE(hold.holding()) << "24 ticks are less than 50 ms";
  EXPECT_EQ(e_ref, e);
  hold.update(e, still, 0.0, gain, true, dt, s, e_ref);
  ASSERT_TRUE(hold.holding());
  EXPECT_EQ(e_ref, Eigen::Vector3d::Zero());
  // The target moves by 3 cm sideways: the reference follows the motion, the offset shrinks by 3 cm.
  e = Eigen::Vector3d(0.1, 0.03, 0.0);
  hold.update(e, still, 0.03, gain, true, dt, s, e_ref);
  EXPECT_NEAR(hold.offset().norm(), 0.07, 1e-12);
  EXPECT_TRUE(e_ref.isApprox(e - Eigen::Vector3d(0.07, 0.0, 0.0), 1e-12));
  // Moved further than the rest of the offset: the whole error is back.
  hold.update(e, still, 0.2, gain, true, dt, s, e_ref);
  EXPECT_FALSE(hold.holding());
  EXPECT_EQ(e_ref, e);

  tasks::StallHold held, moving, off;
  for (int k = 0; k < 100; ++k) {
    held.update(e, still, 0.0, gain, false, dt, s, e_ref);                                     // a held robot
    moving.update(e, e.normalized() * (0.006 * dt), 0.0, gain, true, dt, s, e_ref);            // 6 mm/s towards it
    off.update(e, still, 0.0, gain, true, dt, tasks::StallSettings{0.0, 0.05}, e_ref);         // switched off
  }
  EXPECT_FALSE(held.holding());
  EXPECT_FALSE(moving.holding());
  EXPECT_FALSE(off.holding());
  // A small error asks for no more than twice the stall speed: nothing to hold back.
  tasks::StallHold small;
  for (int k = 0; k < 100; ++k) small.update(Eigen::Vector3d(0.0009, 0, 0), still, 0.0, gain, true, dt, s, e_ref);
  EXPECT_FALSE(small.holding());
}

// In the controller: a hand stalled against the torso rests, follows its target out again and
// reaches a reachable target exactly; a target set while the robot is held is reached after release.
TEST(Controller, StalledHandRestsAndReachesTheNextTarget) {
  auto c = scenario::buildController(test::demoScenario());
  test::enableStallHold(*c);
  auto& left = test::frameTask(*c, "left_wrist");
  left.setTargetPosition({0.0, 0.15, 1.1});  // inside the torso, on the left hand's side
  for (int i = 0; i < 1500; ++i) c->tick(0.002);
  EXPECT_TRUE(left.stalled());
  EXPECT_GT(left.error(), 0.02);
  EXPECT_LT(c->qdot().cwiseAbs().maxCoeff(), 1e-3);
  left.setTargetPosition({0.35, 0.3, 1.05});
  for (int i = 0; i < 1500; ++i) c->tick(0.002);
  EXPECT_FALSE(left.stalled());
  EXPECT_LT(left.error(), 2e-3);

  c->setHold(true);
  c->tick(0.002);
  left.setTargetPosition({0.3, 0.45, 1.2});
  for (int i = 0; i < 200; ++i) c->tick(0.002);
  EXPECT_FALSE(left.stalled()) << "held ticks are no stall";
  c->setHold(false);
  for (int i = 0; i < 1500; ++i) c->tick(0.002);
  EXPECT_LT(left.error(), 2e-3);
}
