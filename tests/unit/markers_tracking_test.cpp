// Object tracking (smoothing, velocity, staleness), the perception configuration and camera poses.
#include "capstack/perception/perception_config.hpp"
#include "capstack/scenario/scenario.hpp"

#include "test_paths.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

using namespace capstack;
using namespace capstack::perception;
using ::testing::HasSubstr;
using nlohmann::json;

namespace {
Eigen::Isometry3d at(const Eigen::Vector3d& p) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = p;
  return X;
}
std::string errorOf(const json& perception, const model::RobotModel& m) {
  try {
    parsePerceptionConfig(perception, m, ".");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(MarkersTracking, VelocityOfAnObjectMovingAtConstantSpeedAndSmoothing) {
  ObjectTracker tracker;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.002);
  const Eigen::Vector3d v(0.2, -0.1, 0.05);
  for (int k = 0; k < 60; ++k) {
    const double t = 0.033 * k;
    const Eigen::Vector3d truth = Eigen::Vector3d(0.5, 0.0, 1.0) + v * t;
    tracker.observe("ball", at(truth + Eigen::Vector3d(noise(rng), noise(rng), noise(rng))), t, 1000.0 + t);
  }
  const TrackedObject* o = tracker.find("ball");
  ASSERT_NE(o, nullptr);
  EXPECT_LT((o->velocity - v).norm(), 0.03) << o->velocity.transpose();
  EXPECT_LT((o->position - (Eigen::Vector3d(0.5, 0.0, 1.0) + v * 0.033 * 59)).norm(), 0.004) << "no lag at constant speed";
  EXPECT_EQ(o->observations, 60u);
}

TEST(MarkersTracking, StaleAfterTheConfiguredTimeAndBackOnTheNextObservation) {
  TrackerConfig cfg;
  cfg.stale_after = 0.3;
  ObjectTracker tracker(cfg);
  bool appeared = false;
  tracker.observe("cup", at({1, 0, 1}), 0.0, 0.0, &appeared);
  EXPECT_TRUE(appeared);
  tracker.observe("cup", at({1.01, 0, 1}), 0.1, 0.1, &appeared);
  EXPECT_FALSE(appeared);
  std::vector<std::string> stale;
  tracker.update(0.35, stale);
  EXPECT_TRUE(stale.empty());
  tracker.update(0.45, stale);
  ASSERT_EQ(stale, std::vector<std::string>{"cup"});
  const TrackedObject* o = tracker.find("cup");
  EXPECT_TRUE(o->stale);
  EXPECT_EQ(o->velocity, Eigen::Vector3d::Zero()) << "a stale object's velocity is unknown";
  EXPECT_GT(o->position.x(), 1.0) << "kept at its last pose";
  tracker.update(0.6, stale);
  EXPECT_EQ(stale.size(), 1u) << "reported once";
  tracker.observe("cup", at({2, 0, 1}), 2.0, 2.0, &appeared);
  EXPECT_TRUE(appeared);
  EXPECT_EQ(tracker.find("cup")->position, Eigen::Vector3d(2, 0, 1)) << "a long gap restarts the filter";
}

TEST(MarkersTracking, DemoScenarioPerceptionLoads) {
  const std::string path = test::sourcePath("models/reemh/scenario.json");
  const scenario::Scenario s = scenario::loadScenario(path);
  const PerceptionConfig c = loadPerceptionConfig(path, s.model);
  ASSERT_EQ(c.cameras.size(), 2u);
  EXPECT_EQ(c.cameras[0].name, "front");
  EXPECT_EQ(c.detector.family, "tag36h11");
  EXPECT_EQ(c.tagSize(2), 0.08);
  EXPECT_EQ(c.tagSize(0), 0.16);
  ASSERT_NE(c.objectForTag(0), nullptr);
  EXPECT_EQ(c.objectForTag(0)->role, Role::Obstacle);
  EXPECT_EQ(c.objectForTag(1)->role, Role::Gaze);
  EXPECT_EQ(c.objectForTag(2)->reach_task, "right_wrist");
  // The fixed camera looks at the robot: the point it looks at is on its optical axis.
  const Eigen::Vector3d p_C = c.cameras[0].X_PC.inverse() * Eigen::Vector3d(0.35, -0.2, 1.0);
  EXPECT_NEAR(p_C.x(), 0.0, 1e-9);
  EXPECT_NEAR(p_C.y(), 0.0, 1e-9);
  EXPECT_GT(p_C.z(), 1.0);
  // The head camera moves with the head.
  const CameraConfig& head = c.cameras[1];
  kinematics::KinematicsData kin(s.model);
  Eigen::VectorXd q = s.home;
  kinematics::forwardKinematics(s.model, kin, q);
  const Eigen::Isometry3d a = cameraPose(head, &kin);
  EXPECT_GT(a.linear().col(2).x(), 0.9) << "looks forward along the head's x axis";
  q[s.model.qIndex("head_1_joint")] += 0.5;
  kinematics::forwardKinematics(s.model, kin, q);
  const Eigen::Isometry3d b = cameraPose(head, &kin);
  EXPECT_NEAR(Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle(), 0.5, 1e-6);
}

TEST(MarkersTracking, ConfigurationErrorsNameTheField) {
  const scenario::Scenario s = scenario::loadScenario(test::sourcePath("models/reemh/scenario.json"));
  const json cam = {{"name", "c"}, {"intrinsics", {{"fx", 600}, {"fy", 600}, {"cx", 320}, {"cy", 240}}}};
  EXPECT_EQ(errorOf({{"cameras", {cam}}}, s.model), "");
  EXPECT_THAT(errorOf({{"cameras", {cam, cam}}}, s.model), HasSubstr("duplicate camera 'c'"));
  EXPECT_THAT(errorOf({{"cameras", {{{"name", "c"}}}}}, s.model), HasSubstr("perception.cameras.c.intrinsics"));
  json linked = cam;
  linked["link"] = "no_link";
  EXPECT_THAT(errorOf({{"cameras", {linked}}}, s.model), HasSubstr("unknown link 'no_link'"));
  EXPECT_THAT(errorOf({{"detector", {{"family", "tag99"}}}}, s.model), HasSubstr("unknown tag family 'tag99'"));
  EXPECT_THAT(errorOf({{"detector", {{"decimate", 0.5}}}}, s.model), HasSubstr("perception.detector.decimate"));
  EXPECT_THAT(errorOf({{"detector", {{"decimate", 1.7}}}}, s.model), HasSubstr("must be 1, 1.5 or an integer"));
  EXPECT_THAT(errorOf({{"detector", {{"min_tag_pixels", 2}}}}, s.model), HasSubstr("perception.detector.min_tag_pixels"));
  json small = cam;
  small["min_tag_pixels"] = 1;
  EXPECT_THAT(errorOf({{"cameras", {small}}}, s.model), HasSubstr("perception.cameras.c.min_tag_pixels"));
  EXPECT_THAT(errorOf({{"cameras", {cam}}, {"max_image_pixels", 1000}}, s.model), HasSubstr("over perception.max_image_pixels"));
  EXPECT_THAT(errorOf({{"objects", {{{"name", "x"}, {"tag", 1}, {"role", "gaze"}}}}}, s.model), HasSubstr("needs 'gaze_task'"));
  EXPECT_THAT(errorOf({{"objects", {{{"name", "x"}, {"tag", 1}, {"role", "fly"}}}}}, s.model), HasSubstr("unknown role 'fly'"));
  EXPECT_THAT(errorOf({{"objects", {{{"name", "x"}, {"tag", 1}}, {{"name", "y"}, {"tag", 1}}}}}, s.model), HasSubstr("tag 1 is mapped twice"));
  EXPECT_THAT(errorOf({{"tag_sizes", {{"a", 0.1}}}}, s.model), HasSubstr("perception.tag_sizes.a"));
  EXPECT_THAT(errorOf({{"tracking", {{"alpha", 0}}}}, s.model), HasSubstr("perception.tracking.alpha"));
  EXPECT_THAT(errorOf("missing.json", s.model), HasSubstr("cannot open"));
}

// What the controller is given of an obstacle moves continuously: every step by exactly the
// velocity it was given (so the collision task's velocity term accounts for all of its motion),
// although each camera frame corrects the estimate by a few millimetres; it catches up the estimate
// within a few blend times, stops when the prediction ends and stays put when stale.
TEST(MarkersTracking, ObstacleMotionIsContinuousAndAgreesWithItsVelocity) {
  TrackerConfig cfg;  // alpha 0.5, beta 0.17, predict 0.2, blend 0.1
  ObjectTracker tracker(cfg);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.002);
  const Eigen::Vector3d v(-0.04, 0.017, 0.0), p0(0.8, -0.5, 1.04);
  ObjectMotion m;
  const double h = 0.002;  // control period
  Eigen::Vector3d prev_p = Eigen::Vector3d::Zero(), prev_v = Eigen::Vector3d::Zero();
  double worst_mismatch = 0.0, worst_lag = 0.0;
  int frames = 0;
  for (int tick = 0; tick <= 2500; ++tick) {  // 5 s, a camera frame every 50 ticks (10 Hz)
    const double t = tick * h;
    if (tick % 50 == 0) {
      const Eigen::Vector3d truth = p0 + v * t;
      const TrackedObject& o = tracker.observe("ball", at(truth + Eigen::Vector3d(noise(rng), noise(rng), noise(rng))), t, t);
      if (o.restarted) m.valid = false;
      ++frames;
    }
    const bool had = m.valid;
    followEstimate(m, *tracker.find("ball"), t, h, cfg);
    if (had) worst_mismatch = std::max(worst_mismatch, (m.position - (prev_p + prev_v * h)).norm());
    if (t > 2.0) worst_lag = std::max(worst_lag, (m.position - (p0 + v * t)).norm());
    prev_p = m.position;
    prev_v = m.velocity;
  }
  EXPECT_EQ(frames, 51);
  EXPECT_LT(worst_mismatch, 1e-12) << "each step moves by the velocity given at the step before";
  EXPECT_LT(worst_lag, 0.008) << "follows the true motion within the pose noise";
  EXPECT_LT((m.velocity - v).norm(), 0.03);

  // The prediction ends (no frame for more than `predict`): it comes to rest near the last estimate.
  const double t_last = 5.0;
  for (int k = 1; k <= 300; ++k) followEstimate(m, *tracker.find("ball"), t_last + k * h, h, cfg);
  EXPECT_LT(m.velocity.norm(), 0.002);
  const TrackedObject& o = *tracker.find("ball");
  EXPECT_LT((m.position - (o.position + o.velocity * cfg.predict)).norm(), 0.001);

  // Stale: it stops where it is.
  std::vector<std::string> stale;
  tracker.update(t_last + 1.0, stale);
  ASSERT_EQ(stale.size(), 1u);
  const Eigen::Vector3d kept = m.position;
  for (int k = 0; k < 10; ++k) followEstimate(m, *tracker.find("ball"), t_last + 1.0 + k * h, h, cfg);
  EXPECT_EQ(m.velocity, Eigen::Vector3d::Zero());
  EXPECT_LT((m.position - kept).norm(), 1e-5);

  // blend 0: the old behaviour, it jumps to the estimate.
  TrackerConfig jump = cfg;
  jump.blend = 0.0;
  ObjectMotion j;
  followEstimate(j, *tracker.find("ball"), t_last + 2.0, h, jump);
  EXPECT_EQ(j.position, tracker.find("ball")->position);
}

TEST(MarkersTracking, BlendIsValidated) {
  EXPECT_THROW(parseTrackerConfig(json{{"blend", -1}}, "t"), std::invalid_argument);
  EXPECT_DOUBLE_EQ(parseTrackerConfig(json{{"blend", 0.05}}, "t").blend, 0.05);
}

// "target_modes": who steers each task an object names (docs/markers.md, "Object or operator").
TEST(MarkersTracking, TargetModesParsedWithClearErrors) {
  const scenario::Scenario s = scenario::loadScenario(test::sourcePath("models/reemh/scenario.json"));
  const json objects = {{{"name", "cup"}, {"tag", 1}, {"role", "gaze"}, {"gaze_task", "head_gaze"}},
                        {{"name", "bottle"}, {"tag", 2}, {"role", "grasp"}, {"reach_task", "right_wrist"}},
                        {{"name", "ball"}, {"tag", 0}, {"role", "obstacle"}, {"gaze_task", "ball_gaze"}}};
  const PerceptionConfig c = parsePerceptionConfig(
      {{"objects", objects}, {"target_modes", {{"head_gaze", "operator"}, {"right_wrist", {{"mode", "blend"}, {"weight", 0.25}}}}}},
      s.model, ".");
  ASSERT_EQ(c.target_modes.size(), 2u);
  EXPECT_EQ(c.target_modes.at("head_gaze").mode, TargetMode::Operator);
  EXPECT_EQ(c.target_modes.at("right_wrist").mode, TargetMode::Blend);
  EXPECT_EQ(c.target_modes.at("right_wrist").weight, 0.25);
  EXPECT_TRUE(parsePerceptionConfig({{"objects", objects}}, s.model, ".").target_modes.empty()) << "not listed: object";
  auto error = [&](const json& modes) { return errorOf({{"objects", objects}, {"target_modes", modes}}, s.model); };
  EXPECT_EQ(error({{"right_wrist", "robot"}}), "perception.target_modes.right_wrist: expected \"object\", \"operator\" or \"blend\"");
  EXPECT_EQ(error({{"left_wrist", "operator"}}), "perception.target_modes.left_wrist: no gaze or grasp object of the map steers this task");
  EXPECT_EQ(error({{"ball_gaze", "operator"}}), "perception.target_modes.ball_gaze: no gaze or grasp object of the map steers this task")
      << "an obstacle steers nothing";
  EXPECT_EQ(error({{"right_wrist", {{"mode", "object"}, {"weight", 0.5}}}}), "perception.target_modes.right_wrist.weight: only for mode \"blend\"");
  EXPECT_EQ(error({{"right_wrist", {{"mode", "blend"}, {"weight", 1.5}}}}), "perception.target_modes.right_wrist.weight: must be in [0, 1]");
  EXPECT_EQ(error({{"right_wrist", {{"mode", "blend"}, {"share", 0.5}}}}),
            "perception.target_modes.right_wrist.share: unknown field (expected mode, weight)");
  EXPECT_EQ(error({{"right_wrist", {{"weight", 0.5}}}}), "perception.target_modes.right_wrist.mode: missing");
  EXPECT_EQ(error(json::array()), "perception.target_modes: expected {task: mode}");
}
