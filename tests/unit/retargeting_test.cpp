// Skeleton retargeting: formats and axes, the torso frame, scaling, mirror, gating, filter.
#include "capstack/retargeting/body_pose.hpp"
#include "capstack/retargeting/retargeter.hpp"
#include "capstack/scenario/skeleton_setup.hpp"
#include "capstack/tasks/multi_point_task.hpp"
#include "demo_controller.hpp"
#include "test_paths.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

using namespace capstack;
using namespace capstack::retargeting;

namespace {

// A synthetic operator in canonical axes (x forward, y left, z up), shoulders 0.4 m apart,
// upper arm 0.3 m, forearm 0.25 m, arms hanging unless given.
struct Operator {
  Eigen::Vector3d ls{0, 0.2, 1.4}, rs{0, -0.2, 1.4}, lh{0, 0.12, 0.9}, rh{0, -0.12, 0.9};
  Eigen::Vector3d le = ls + Eigen::Vector3d(0, 0, -0.3), re = rs + Eigen::Vector3d(0, 0, -0.3);
  Eigen::Vector3d lw = le + Eigen::Vector3d(0, 0, -0.25), rw = re + Eigen::Vector3d(0, 0, -0.25);
  Eigen::Vector3d nose{0.1, 0, 1.6}, lear{0, 0.07, 1.6}, rear{0, -0.07, 1.6};

  BodyPose pose(double t = 0.0) const {
    BodyPose p;
    p.capture_time = t;
    auto set = [&](BodyJoint j, const Eigen::Vector3d& x) { p[j] = {x, 1.0}; };
    set(BodyJoint::LeftShoulder, ls); set(BodyJoint::RightShoulder, rs); set(BodyJoint::LeftHip, lh); set(BodyJoint::RightHip, rh);
    set(BodyJoint::LeftElbow, le); set(BodyJoint::RightElbow, re); set(BodyJoint::LeftWrist, lw); set(BodyJoint::RightWrist, rw);
    set(BodyJoint::Nose, nose); set(BodyJoint::LeftEar, lear); set(BodyJoint::RightEar, rear);
    return p;
  }
};

struct Robot {
  model::RobotModel model = model::loadUrdfFile(test::demoUrdf());
  kinematics::KinematicsData kin{model};
  Robot() { kinematics::forwardKinematics(model, kin, model.neutralConfiguration()); }
  Eigen::Vector3d at(const std::string& link) const { return kin.X_WL[static_cast<std::size_t>(model.requireLink(link))].translation(); }
};

RetargetConfig unfiltered() {
  RetargetConfig c;
  c.filter = {1e6, 0.0, 1e6};  // cutoff so high the filter passes samples through
  c.max_jump = 10.0;
  return c;
}

}  // namespace

TEST(BodyPose, FormatsMapToCanonicalJointsAndAxes) {
  // MediaPipe: y down, operator facing the camera (forward = −z); left shoulder at image right (+x).
  std::vector<Eigen::Vector3d> mp(33, Eigen::Vector3d::Zero());
  mp[11] = {0.2, -0.5, 0.0};   // left shoulder: up 0.5, left 0.2
  mp[15] = {0.2, 0.0, -0.3};   // left wrist: 0.3 in front
  const BodyPose p = fromKeypoints(SkeletonFormat::MediaPipePose, mp, {}, defaultAxes(SkeletonFormat::MediaPipePose), false, 1.0);
  EXPECT_TRUE(p[BodyJoint::LeftShoulder].p.isApprox(Eigen::Vector3d(0.0, 0.2, 0.5)));
  EXPECT_TRUE(p[BodyJoint::LeftWrist].p.isApprox(Eigen::Vector3d(0.3, 0.2, 0.0)));
  // Mirror swaps sides and the lateral axis.
  const BodyPose m = fromKeypoints(SkeletonFormat::MediaPipePose, mp, {}, defaultAxes(SkeletonFormat::MediaPipePose), true, 1.0);
  EXPECT_TRUE(m[BodyJoint::RightShoulder].p.isApprox(Eigen::Vector3d(0.0, -0.2, 0.5)));
  // Kinect v2: y up, operator facing the sensor; ShoulderLeft = 4.
  std::vector<Eigen::Vector3d> k(25, Eigen::Vector3d::Zero());
  k[4] = {-0.2, 0.5, 2.0};
  const BodyPose kp = fromKeypoints(SkeletonFormat::KinectV2, k, {}, defaultAxes(SkeletonFormat::KinectV2), false, 0.0);
  EXPECT_TRUE(kp[BodyJoint::LeftShoulder].p.isApprox(Eigen::Vector3d(-2.0, 0.2, 0.5)));
  EXPECT_EQ(kp[BodyJoint::LeftEar].confidence, 0.0) << "Kinect has no ears";
  EXPECT_THROW(fromKeypoints(SkeletonFormat::Coco17, mp, {}, {}, false, 0.0), std::invalid_argument);
  EXPECT_THROW(makeAxisConvention({0, 0, 1}, {0, 0.5, 1}), std::invalid_argument);
  EXPECT_EQ(skeletonFormatFromName("body25"), SkeletonFormat::Body25);
  EXPECT_EQ(bodyJointFromName("right_elbow"), BodyJoint::RightElbow);
}

TEST(Retargeter, TorsoFrameAndScaledTargets) {
  const Robot r;
  Retargeter rt(r.model, unfiltered());
  Operator op;
  // Left arm straight forward, right arm straight out to the side.
  op.le = op.ls + Eigen::Vector3d(0.3, 0, 0);
  op.lw = op.le + Eigen::Vector3d(0.25, 0, 0);
  op.re = op.rs + Eigen::Vector3d(0, -0.3, 0);
  op.rw = op.re + Eigen::Vector3d(0, -0.25, 0);
  rt.calibrateTPose(op.pose());
  const auto& out = rt.update(op.pose(), r.kin);
  ASSERT_TRUE(out.torso_valid);
  const Eigen::Vector3d ls = r.at("arm_left_1_link"), rs = r.at("arm_right_1_link");
  const double lu = rt.robotLength(Arm::Left, false), lf = rt.robotLength(Arm::Left, true);
  ASSERT_TRUE(out.arms[0].elbow && out.arms[0].wrist && out.arms[1].elbow && out.arms[1].wrist);
  const double reach = 0.97 * (lu + lf);
  EXPECT_NEAR((*out.arms[0].wrist - ls).norm(), std::min(lu + lf, reach), 1e-9) << "scaled to the robot's forearm, clamped to its reach";
  EXPECT_GT((*out.arms[0].wrist - ls).normalized().x(), 0.999);
  // The wrist pulled in to 97 % of the reach: the elbow bends (up, the default plane of an arm
  // pointing forward) so that the robot's own limb lengths reach it.
  EXPECT_NEAR((*out.arms[0].elbow - ls).norm(), lu, 1e-9);
  EXPECT_NEAR((*out.arms[0].wrist - *out.arms[0].elbow).norm(), lf, 1e-9);
  EXPECT_LT(out.arms[0].elbow->z(), ls.z() - 0.01) << out.arms[0].elbow->transpose();
  EXPECT_NEAR(out.arms[0].elbow->y(), ls.y(), 1e-9);
  EXPECT_GT((*out.arms[1].wrist - rs).normalized().dot(-Eigen::Vector3d::UnitY()), 0.999);
  EXPECT_LT(out.arms[1].elbow->x(), rs.x() - 0.01) << "a straight arm sideways bends forwards: the elbow goes back";
  EXPECT_NEAR(rt.operatorLength(Arm::Left, false), 0.3, 1e-12);
  ASSERT_TRUE(out.gaze);
  EXPECT_GT((*out.gaze - r.at("head_2_link")).normalized().x(), 0.99) << "the operator looks ahead";
}

TEST(Retargeter, TurningTheOperatorDoesNotTurnTheTargets) {
  const Robot r;
  Retargeter rt(r.model, unfiltered());
  Operator op;
  op.le = op.ls + Eigen::Vector3d(0.3, 0, 0);
  op.lw = op.le + Eigen::Vector3d(0.2, 0, 0);
  const Eigen::Vector3d first = *rt.update(op.pose(), r.kin).arms[0].wrist;
  // The same posture with the whole operator turned 90° about z and shifted.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Operator turned;
  for (auto [dst, src] : {std::pair{&turned.ls, &op.ls}, {&turned.rs, &op.rs}, {&turned.lh, &op.lh}, {&turned.rh, &op.rh},
                          {&turned.le, &op.le}, {&turned.re, &op.re}, {&turned.lw, &op.lw}, {&turned.rw, &op.rw}})
    *dst = R * *src + Eigen::Vector3d(1, 2, 0);
  rt.reset();
  const Eigen::Vector3d second = *rt.update(turned.pose(), r.kin).arms[0].wrist;
  EXPECT_LT((first - second).norm(), 1e-9);
}

TEST(Retargeter, LowConfidenceHoldsAndJumpsAreLimited) {
  const Robot r;
  RetargetConfig cfg = unfiltered();
  cfg.max_jump = 0.05;
  Retargeter rt(r.model, cfg);
  Operator op;
  const Eigen::Vector3d before = *rt.update(op.pose(0.0), r.kin).arms[1].wrist;
  BodyPose p = op.pose(0.1);
  p[BodyJoint::RightWrist].p += Eigen::Vector3d(0.3, 0, 0);
  p[BodyJoint::RightWrist].confidence = 0.2;
  EXPECT_TRUE(rt.update(p, r.kin).arms[1].wrist->isApprox(before)) << "a low-confidence wrist holds its target";
  p[BodyJoint::RightWrist].confidence = 0.9;
  const Eigen::Vector3d after = *rt.update(p, r.kin).arms[1].wrist;
  EXPECT_NEAR((after - before).norm(), 0.05, 1e-9) << "a 0.3 m jump is limited to max_jump";
  BodyPose no_torso = op.pose(0.2);
  no_torso[BodyJoint::LeftHip].confidence = 0.0;
  EXPECT_FALSE(rt.update(no_torso, r.kin).torso_valid);
}

TEST(Retargeter, RunningMedianOfObservedLengths) {
  const Robot r;
  Retargeter rt(r.model, unfiltered());
  Operator op;
  for (int i = 0; i < 20; ++i) {
    BodyPose p = op.pose(0.01 * i);
    if (i % 5 == 0) p[BodyJoint::LeftElbow].p.z() -= 0.2;  // an outlier every fifth frame
    rt.update(p, r.kin);
  }
  EXPECT_NEAR(rt.operatorLength(Arm::Left, false), 0.3, 1e-12) << "the median ignores the outliers";
}

TEST(OneEuroFilter, SmoothsNoiseAndFollowsFastMotion) {
  OneEuroFilter slow({1.0, 0.0, 1.0}), adaptive({1.0, 5.0, 1.0});
  double err_slow = 0.0, err_adaptive = 0.0;
  std::uint32_t seed = 1;
  auto noise = [&] { seed = seed * 1664525u + 1013904223u; return (static_cast<double>(seed >> 8) / 16777216.0 - 0.5) * 0.02; };
  double still_jitter = 0.0;
  Eigen::Vector3d prev = Eigen::Vector3d::Zero();
  for (int i = 0; i < 300; ++i) {  // 1 s still with noise, then 2 m/s motion
    const double t = i / 100.0;
    const double x = t < 1.0 ? 0.0 : 2.0 * (t - 1.0);
    const Eigen::Vector3d z(x + noise(), 0, 0);
    const Eigen::Vector3d a = slow.filter(z, t), b = adaptive.filter(z, t);
    if (t > 0.5 && t < 1.0) still_jitter = std::max(still_jitter, std::abs(b.x() - prev.x()));
    prev = b;
    if (t > 2.5) {
      err_slow = std::max(err_slow, std::abs(a.x() - x));
      err_adaptive = std::max(err_adaptive, std::abs(b.x() - x));
    }
  }
  EXPECT_LT(still_jitter, 0.005) << "noise of ±1 cm is smoothed at rest";
  EXPECT_LT(err_adaptive, 0.5 * err_slow) << "beta raises the cutoff with speed: less lag";
  EXPECT_EQ(slow.filter(Eigen::Vector3d(9, 9, 9), 1.0), slow.filter(Eigen::Vector3d(9, 9, 9), 1.0)) << "old samples change nothing";
}

TEST(BodyPose, MirroredSelfieFrameEqualsTheUnmirroredOne) {
  // A selfie camera shows the operator reflected: image x flips and the tracker labels each side
  // by where it appears. mirror=true must give back the pose of the unmirrored frame.
  std::vector<Eigen::Vector3d> direct(33, Eigen::Vector3d::Zero()), selfie(33, Eigen::Vector3d::Zero());
  direct[11] = {0.2, -0.45, 0.0}; direct[12] = {-0.2, -0.45, 0.0};
  direct[13] = {0.3, -0.3, -0.2}; direct[14] = {-0.25, -0.2, 0.0};
  direct[15] = {0.35, -0.5, -0.4}; direct[16] = {-0.25, 0.0, 0.0};
  direct[23] = {0.1, 0.0, 0.0}; direct[24] = {-0.1, 0.0, 0.0};
  const int swap[][2] = {{11, 12}, {13, 14}, {15, 16}, {23, 24}, {7, 8}};
  selfie = direct;
  for (const auto& [a, b] : swap) std::swap(selfie[static_cast<std::size_t>(a)], selfie[static_cast<std::size_t>(b)]);
  for (auto& p : selfie) p.x() = -p.x();
  const auto axes = defaultAxes(SkeletonFormat::MediaPipePose);
  const BodyPose a = fromKeypoints(SkeletonFormat::MediaPipePose, direct, {}, axes, false, 0.0);
  const BodyPose b = fromKeypoints(SkeletonFormat::MediaPipePose, selfie, {}, axes, true, 0.0);
  for (int j = 0; j < kBodyJointCount; ++j)
    EXPECT_TRUE(a.joints[static_cast<std::size_t>(j)].p.isApprox(b.joints[static_cast<std::size_t>(j)].p, 1e-12) ||
                a.joints[static_cast<std::size_t>(j)].p.norm() < 1e-12)
        << toString(static_cast<BodyJoint>(j));
  EXPECT_GT(a[BodyJoint::LeftWrist].p.x(), 0.3) << "the left wrist is in front of the operator";
}

TEST(BodyPose, OtherFormatsAndNamedJoints) {
  // COCO-17 and BODY_25 lifted to 3-D in camera axes; their left wrist is index 9 / 7.
  std::vector<Eigen::Vector3d> coco(17, Eigen::Vector3d::Zero()), body(25, Eigen::Vector3d::Zero());
  coco[9] = {0.3, -0.1, 2.0};
  body[7] = {0.3, -0.1, 2.0};
  const BodyPose c = fromKeypoints(SkeletonFormat::Coco17, coco, {}, defaultAxes(SkeletonFormat::Coco17), false, 0.0);
  const BodyPose b = fromKeypoints(SkeletonFormat::Body25, body, {}, defaultAxes(SkeletonFormat::Body25), false, 0.0);
  EXPECT_TRUE(c[BodyJoint::LeftWrist].p.isApprox(Eigen::Vector3d(-2.0, 0.3, 0.1)));
  EXPECT_TRUE(b[BodyJoint::LeftWrist].p.isApprox(c[BodyJoint::LeftWrist].p));
  std::vector<double> conf(17, 0.9);
  conf[9] = 0.1;
  EXPECT_DOUBLE_EQ(fromKeypoints(SkeletonFormat::Coco17, coco, conf, {}, false, 0.0)[BodyJoint::LeftWrist].confidence, 0.1);
  std::vector<double> bad_conf(3, 1.0);
  EXPECT_THROW(fromKeypoints(SkeletonFormat::Coco17, coco, bad_conf, {}, false, 0.0), std::invalid_argument);
  coco[9].x() = std::nan("");
  EXPECT_THROW(fromKeypoints(SkeletonFormat::Coco17, coco, {}, {}, false, 0.0), std::invalid_argument);

  const std::vector<std::string> names = {"left_shoulder", "left_wrist"};
  const std::vector<Eigen::Vector3d> pts = {{0, 0.2, 1.4}, {0.5, 0.2, 1.4}};
  const BodyPose n = fromNamedJoints(names, pts, {}, AxisConvention{}, false, 2.0);
  EXPECT_TRUE(n[BodyJoint::LeftWrist].p.isApprox(pts[1]));
  EXPECT_EQ(n[BodyJoint::RightWrist].confidence, 0.0) << "joints not given are missing";
  EXPECT_EQ(n.capture_time, 2.0);
  const BodyPose nm = fromNamedJoints(names, pts, {}, AxisConvention{}, true, 2.0);
  EXPECT_TRUE(nm[BodyJoint::RightWrist].p.isApprox(Eigen::Vector3d(0.5, -0.2, 1.4)));
  const std::vector<std::string> unknown = {"left_shoulder", "left_knee"}, twice = {"left_wrist", "left_wrist"};
  try {
    fromNamedJoints(unknown, pts, {}, AxisConvention{}, false, 0.0);
    ADD_FAILURE() << "unknown joint accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("left_knee"), std::string::npos);
  }
  EXPECT_THROW(fromNamedJoints(twice, pts, {}, AxisConvention{}, false, 0.0), std::invalid_argument);
  // A custom axis convention: z forward, y up (e.g. a camera looking along −z at the operator's back).
  const AxisConvention yup = makeAxisConvention({0, 2, 0}, {0, 0, 1});
  EXPECT_TRUE(toCanonical({1, 2, 3}, yup, false).isApprox(Eigen::Vector3d(3, 1, 2)));
}

TEST(Retargeter, ScalingModes) {
  const Robot r;
  Operator op;  // upper arm 0.3, forearm 0.25; arms straight forward
  op.le = op.ls + Eigen::Vector3d(0.3, 0, 0);
  op.lw = op.le + Eigen::Vector3d(0.25, 0, 0);
  const Eigen::Vector3d ls = r.at("arm_left_1_link");
  for (const Scaling mode : {Scaling::Limb, Scaling::Arm, Scaling::None}) {
    RetargetConfig cfg = unfiltered();
    cfg.scaling = mode;
    cfg.reach_fraction = 1.0;
    Retargeter rt(r.model, cfg);
    const auto& out = rt.update(op.pose(), r.kin);
    ASSERT_TRUE(out.arms[0].elbow && out.arms[0].wrist);
    const double lu = rt.robotLength(Arm::Left, false), lf = rt.robotLength(Arm::Left, true);
    const double elbow = (*out.arms[0].elbow - ls).norm(), wrist = (*out.arms[0].wrist - ls).norm();
    switch (mode) {
      case Scaling::Limb: EXPECT_NEAR(elbow, lu, 1e-9); EXPECT_NEAR(wrist, lu + lf, 1e-9); break;
      case Scaling::Arm:
        EXPECT_NEAR(elbow, std::min(0.3 * (lu + lf) / 0.55, lu), 1e-9) << "the elbow stays within the robot's upper arm";
        EXPECT_NEAR(wrist, lu + lf, 1e-9);
        break;
      case Scaling::None:
        EXPECT_NEAR(elbow, 0.3, 1e-9);
        EXPECT_NEAR(wrist, std::min(0.55, lu + lf), 1e-9);
        break;
    }
    EXPECT_FALSE(out.arms[0].wrist_clamped);
  }
  EXPECT_EQ(scalingFromName("arm"), Scaling::Arm);
  EXPECT_FALSE(scalingFromName("metres"));
}

TEST(Retargeter, ReachClampAndFeedForwardVelocity) {
  const Robot r;
  RetargetConfig cfg = unfiltered();
  cfg.scaling = Scaling::None;
  Retargeter rt(r.model, cfg);
  Operator op;
  op.le = op.ls + Eigen::Vector3d(0.4, 0, 0);  // a long operator arm: 0.8 m > the robot's reach
  op.lw = op.le + Eigen::Vector3d(0.4, 0, 0);
  const auto& out = rt.update(op.pose(0.0), r.kin);
  const double reach = 0.97 * (rt.robotLength(Arm::Left, false) + rt.robotLength(Arm::Left, true));
  EXPECT_TRUE(out.arms[0].wrist_clamped);
  EXPECT_NEAR((*out.arms[0].wrist - r.at("arm_left_1_link")).norm(), reach, 1e-9);
  // The right hand moves up at 0.3 m/s: the targets' velocity follows (capture times, 30 Hz).
  Operator moving;
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  for (int i = 0; i < 5; ++i) {
    moving.rw = moving.re + Eigen::Vector3d(0.1, 0, -0.25 + 0.01 * i);
    v = rt.update(moving.pose(1.0 + i / 30.0), r.kin).arms[1].wrist_velocity;
  }
  EXPECT_NEAR(v.z(), 0.3, 1e-6) << "scaling none: the operator's speed";
  EXPECT_EQ(rt.update(moving.pose(5.0), r.kin).arms[1].wrist_velocity, Eigen::Vector3d::Zero()) << "a gap resets the velocity";
}

TEST(Retargeter, FilterSmoothsTargetsOfANoisyOperator) {
  const Robot r;
  RetargetConfig cfg;  // default One Euro filter
  cfg.max_jump = 10.0;
  Retargeter filtered(r.model, cfg), raw(r.model, unfiltered());
  Operator op;
  std::uint32_t seed = 7;
  auto noise = [&] { seed = seed * 1664525u + 1013904223u; return (static_cast<double>(seed >> 8) / 16777216.0 - 0.5) * 0.02; };
  double jitter_f = 0.0, jitter_r = 0.0;
  Eigen::Vector3d pf = Eigen::Vector3d::Zero(), pr = Eigen::Vector3d::Zero();
  for (int i = 0; i < 90; ++i) {
    BodyPose p = op.pose(i / 30.0);
    p[BodyJoint::LeftWrist].p += Eigen::Vector3d(noise(), noise(), noise());
    const Eigen::Vector3d f = *filtered.update(p, r.kin).arms[0].wrist, w = *raw.update(p, r.kin).arms[0].wrist;
    if (i > 30) {
      jitter_f = std::max(jitter_f, (f - pf).norm());
      jitter_r = std::max(jitter_r, (w - pr).norm());
    }
    pf = f;
    pr = w;
  }
  EXPECT_LT(jitter_f, 0.5 * jitter_r) << "the One Euro filter removes most of a ±1 cm tracker noise at rest";
}

TEST(Retargeter, TPoseCalibrationFixesTheLengths) {
  const Robot r;
  Retargeter rt(r.model, unfiltered());
  Operator tpose;
  tpose.le = tpose.ls + Eigen::Vector3d(0, 0.32, 0);
  tpose.lw = tpose.le + Eigen::Vector3d(0, 0.27, 0);
  tpose.re = tpose.rs + Eigen::Vector3d(0, -0.31, 0);
  tpose.rw = tpose.re + Eigen::Vector3d(0, -0.26, 0);
  rt.calibrateTPose(tpose.pose());
  EXPECT_TRUE(rt.calibrated());
  EXPECT_NEAR(rt.operatorLength(Arm::Left, true), 0.27, 1e-12);
  Operator bent;  // later frames with other apparent lengths do not change the calibration
  bent.le = bent.ls + Eigen::Vector3d(0.1, 0, -0.2);
  rt.update(bent.pose(0.1), r.kin);
  EXPECT_NEAR(rt.operatorLength(Arm::Left, false), 0.32, 1e-12);
  BodyPose missing = tpose.pose();
  missing[BodyJoint::RightWrist].confidence = 0.1;
  EXPECT_THROW(rt.calibrateTPose(missing), std::invalid_argument);
  rt.reset();
  EXPECT_FALSE(rt.calibrated());
}

TEST(SkeletonSetup, ParsedOverDefaultsWithClearErrors) {
  using scenario::parseSkeletonSetup;
  const auto s = parseSkeletonSetup(nlohmann::json::parse(R"({"task": "sk", "filter": {"beta": 0.9}, "scaling": "arm",
      "max_jump": 0.1, "yield": ["left_wrist"], "sources": {"cam": {"up": [0, -1, 0], "forward": [0, 0, -1], "mirror": true}}})"),
                                    {}, "skeleton");
  EXPECT_EQ(s.task, "sk");
  EXPECT_DOUBLE_EQ(s.retarget.filter.beta, 0.9);
  EXPECT_DOUBLE_EQ(s.retarget.filter.min_cutoff, RetargetConfig{}.filter.min_cutoff) << "fields not given keep their values";
  EXPECT_EQ(s.retarget.scaling, Scaling::Arm);
  ASSERT_TRUE(s.sources.count("cam"));
  EXPECT_TRUE(s.sources.at("cam").mirror);
  EXPECT_TRUE(s.sources.at("cam").axes.up.isApprox(-Eigen::Vector3d::UnitY()));
  const auto again = parseSkeletonSetup(scenario::toJson(s), {}, "skeleton");
  EXPECT_EQ(scenario::toJson(again), scenario::toJson(s)) << "toJson round-trips";
  auto error = [](const char* text) {
    try {
      parseSkeletonSetup(nlohmann::json::parse(text), {}, "skeleton");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error(R"({"gating": 0.5})"), "skeleton.gating: unknown field");
  EXPECT_EQ(error(R"({"min_confidence": 2})"), "skeleton.min_confidence: must be in [0, 1]");
  EXPECT_EQ(error(R"({"filter": {"min_cutoff": 0}})"), "skeleton.filter.min_cutoff: must be > 0");
  EXPECT_EQ(error(R"({"scaling": "metres"})"), "skeleton.scaling: expected \"limb\", \"arm\" or \"none\"");
  EXPECT_NE(error(R"({"sources": {"c": {"up": [0, 0, 1], "forward": [0, 0.5, 1]}}})").find("orthogonal"), std::string::npos);
  EXPECT_EQ(error(R"({"sources": {"c": {"up": [0, 0, 1]}}})"), "skeleton.sources.c: give both up and forward");
}

namespace {

// A tracked operator over time: the body sways slowly (3 cm circles, 6 s), the arms are held
// bent forward, every keypoint has ±3 mm of tracker noise. 30 Hz frames.
struct Recording {
  static constexpr double kRate = 30.0;
  std::uint32_t seed = 11;
  double noise() {
    seed = seed * 1664525u + 1013904223u;
    return (static_cast<double>(seed >> 8) / 16777216.0 - 0.5) * 0.006;
  }
  BodyPose frame(int i) {
    const double t = i / kRate;
    const Eigen::Vector3d sway(0.03 * std::cos(2 * M_PI * t / 6.0), 0.03 * std::sin(2 * M_PI * t / 6.0), 0.0);
    Operator op;
    op.le = op.ls + Eigen::Vector3d(0.1, 0.05, -0.28);
    op.lw = op.le + Eigen::Vector3d(0.24, 0.0, 0.07);
    op.re = op.rs + Eigen::Vector3d(0.12, -0.05, -0.27);
    op.rw = op.re + Eigen::Vector3d(0.23, 0.03, 0.08);
    BodyPose p = op.pose(t);
    for (auto& k : p.joints) k.p += sway + Eigen::Vector3d(noise(), noise(), noise());
    return p;
  }
};

// The corruptions real trackers produce, on frame i of a clean recording.
void corrupt(BodyPose& p, int i) {
  auto at = [&](BodyJoint j) -> Keypoint& { return p[j]; };
  if (i == 60) at(BodyJoint::RightShoulder).p += Eigen::Vector3d(100, 0, 0);  // one frame 100 m off
  if (i == 80) at(BodyJoint::LeftElbow).p = Eigen::Vector3d(-40, 70, 3);
  if (i >= 100 && i < 110) at(BodyJoint::LeftWrist).confidence = 0.0;           // a 10-frame dropout
  if (i >= 100 && i < 110) at(BodyJoint::LeftWrist).p.setZero();
  if (i >= 150 && i < 153) {                                                     // left/right arms swapped
    std::swap(at(BodyJoint::LeftElbow), at(BodyJoint::RightElbow));
    std::swap(at(BodyJoint::LeftWrist), at(BodyJoint::RightWrist));
  }
  if (i == 200 || i == 201)                                                      // everything at confidence 0
    for (auto& k : p.joints) k.confidence = 0.0, k.p = Eigen::Vector3d(0.5, 0.5, 0.5);
  if (i == 230) at(BodyJoint::RightWrist).p += Eigen::Vector3d(0, 0, 100);
  if (i == 260) at(BodyJoint::LeftHip).p += Eigen::Vector3d(0, 0, -0.18);        // a plausible-speed bone break
}

// Max deviation of each target from the clean run over the recording, and the largest filter
// state seen (distance from the robot's shoulder, rate).
struct GateRun {
  double deviation = 0.0, filter_distance = 0.0, filter_rate = 0.0;
  std::vector<std::pair<int, std::string>> rejected;  // frame, joint:reason
  bool all_targets = true;
};

GateRun runGated(const RetargetConfig& cfg) {
  const Robot r;
  Retargeter clean(r.model, cfg), dirty(r.model, cfg);
  Recording rec;
  GateRun run;
  const Eigen::Vector3d S[2] = {r.at("arm_left_1_link"), r.at("arm_right_1_link")};
  for (int i = 0; i < 300; ++i) {
    const BodyPose p = rec.frame(i);
    BodyPose q = p;
    corrupt(q, i);
    const auto& a = clean.update(p, r.kin);
    const auto& b = dirty.update(q, r.kin);
    for (int j = 0; j < kBodyJointCount; ++j)
      if (dirty.gate().rejection(static_cast<BodyJoint>(j)) != Rejection::None)
        run.rejected.emplace_back(i, std::string(toString(static_cast<BodyJoint>(j))) + ":" +
                                         toString(dirty.gate().rejection(static_cast<BodyJoint>(j))));
    if (i < 30) continue;  // lengths and bones settle
    for (std::size_t arm = 0; arm < 2; ++arm)
      for (const bool wrist : {false, true}) {
        const auto& ta = wrist ? a.arms[arm].wrist : a.arms[arm].elbow;
        const auto& tb = wrist ? b.arms[arm].wrist : b.arms[arm].elbow;
        if (!ta || !tb) {
          run.all_targets = false;
          continue;
        }
        run.deviation = std::max(run.deviation, (*ta - *tb).norm());
        const OneEuroFilter& f = dirty.filter(static_cast<Arm>(arm), wrist);
        run.filter_distance = std::max(run.filter_distance, (f.value() - S[arm]).norm());
        run.filter_rate = std::max(run.filter_rate, f.derivative().norm());
      }
  }
  return run;
}

bool rejectedAt(const GateRun& run, int frame, const std::string& what) {
  for (const auto& [f, w] : run.rejected)
    if (f == frame && w == what) return true;
  return false;
}

}  // namespace

TEST(OutlierGate, TrackerOutliersMoveNoTargetMoreThan2cm) {
  const GateRun run = runGated(RetargetConfig{});
  EXPECT_TRUE(run.all_targets) << "every outlier is shorter than hold_time: the targets hold, none drops";
  EXPECT_LT(run.deviation, 0.02) << "a target moved by an outlier";
  EXPECT_LT(run.filter_distance, 1.0) << "the filters' state stays within the robot's arm";
  EXPECT_LT(run.filter_rate, 1.0) << "and their rate stays that of the operator";
  EXPECT_TRUE(rejectedAt(run, 60, "right_shoulder:speed"));
  EXPECT_TRUE(rejectedAt(run, 80, "left_elbow:speed"));
  EXPECT_TRUE(rejectedAt(run, 100, "left_wrist:confidence"));
  EXPECT_TRUE(rejectedAt(run, 109, "left_wrist:confidence"));
  for (const char* j : {"left_elbow", "right_elbow", "left_wrist", "right_wrist"})
    for (int f = 150; f < 153; ++f) EXPECT_TRUE(rejectedAt(run, f, std::string(j) + ":speed") || rejectedAt(run, f, std::string(j) + ":bone")) << j << " frame " << f;
  EXPECT_TRUE(rejectedAt(run, 200, "left_shoulder:confidence"));
  EXPECT_TRUE(rejectedAt(run, 230, "right_wrist:speed"));
  EXPECT_TRUE(rejectedAt(run, 260, "left_hip:bone")) << "18 cm in one frame is under the speed bound, not under the bone bound";
  for (const auto& [f, w] : run.rejected)
    EXPECT_TRUE(f == 60 || f == 80 || (f >= 100 && f < 110) || (f >= 150 && f < 153) || f == 200 || f == 201 || f == 230 || f == 260)
        << "clean frame " << f << " rejected: " << w;
}

TEST(OutlierGate, WithoutTheGateTheSameRecordingMovesTargets) {
  RetargetConfig off;
  off.min_confidence = 0.0;
  off.outliers.max_speed = 1e9;
  off.outliers.bone_tolerance = 1e9;
  const GateRun run = runGated(off);
  EXPECT_GT(run.deviation, 0.1) << "the recording's outliers do matter (this is what the gate removes)";
}

TEST(OutlierGate, HoldsForHoldTimeThenDropsAndReacquires) {
  const Robot r;
  RetargetConfig cfg = unfiltered();
  cfg.outliers.hold_time = 0.3;
  Retargeter rt(r.model, cfg);
  Recording rec;
  std::optional<Eigen::Vector3d> before;
  for (int i = 0; i < 90; ++i) {
    BodyPose p = rec.frame(i);
    const bool lost = i >= 30 && i < 60;  // the right wrist is lost for 1 s
    if (lost) p[BodyJoint::RightWrist].confidence = 0.0;
    const auto& out = rt.update(p, r.kin);
    const double since = (i - 29) / Recording::kRate;  // since the last good sample
    if (i == 29) before = out.arms[1].wrist;
    if (lost && since < 0.29) {
      EXPECT_EQ(rt.gate().state(BodyJoint::RightWrist), KeypointState::Held) << i;
      ASSERT_TRUE(out.arms[1].wrist);
      EXPECT_TRUE(out.arms[1].wrist->isApprox(*before)) << "held, not moved";
      EXPECT_FALSE(out.arms[1].wrist_set);
      EXPECT_TRUE(out.arms[1].elbow_set) << "the elbow does not depend on the wrist";
    } else if (lost && since > 0.31) {
      EXPECT_EQ(rt.gate().state(BodyJoint::RightWrist), KeypointState::Dropped) << i;
      EXPECT_FALSE(out.arms[1].wrist) << "dropped after hold_time";
      EXPECT_FALSE(rt.filter(Arm::Right, true).initialised());
    } else if (i >= 60) {
      EXPECT_EQ(rt.gate().state(BodyJoint::RightWrist), KeypointState::Ok);
      EXPECT_TRUE(out.arms[1].wrist && out.arms[1].wrist_set) << "reacquired";
    }
  }
  EXPECT_GE(rt.gate().rejections(BodyJoint::RightWrist), 8u) << "rejected while held; missing after the drop";
  EXPECT_LE(rt.gate().rejections(BodyJoint::RightWrist), 10u);
  EXPECT_EQ(rt.gate().rejections(BodyJoint::LeftWrist), 0u);
}

TEST(Retargeter, EveryTargetStaysInTheRobotsWorkspace) {
  const Robot r;
  RetargetConfig cfg = unfiltered();
  cfg.scaling = Scaling::None;  // the operator's metres: a long arm reaches past the robot's
  Retargeter rt(r.model, cfg);
  Operator op;
  op.le = op.ls + Eigen::Vector3d(0.45, 0, 0);
  op.lw = op.le + Eigen::Vector3d(0.4, 0, 0);
  const auto& out = rt.update(op.pose(0.0), r.kin);
  const Eigen::Vector3d S = r.at("arm_left_1_link");
  const double lu = rt.robotLength(Arm::Left, false), lf = rt.robotLength(Arm::Left, true);
  ASSERT_GT(0.45, lu) << "the operator's upper arm is longer than the robot's";
  ASSERT_TRUE(out.arms[0].elbow && out.arms[0].wrist);
  EXPECT_TRUE(out.arms[0].elbow_clamped);
  EXPECT_NEAR((*out.arms[0].elbow - S).norm(), lu, 1e-9) << "the elbow is clamped to the robot's upper arm";
  EXPECT_NEAR((*out.arms[0].wrist - S).norm(), 0.97 * (lu + lf), 1e-9);
  EXPECT_FALSE(out.arms[1].elbow_clamped) << "the hanging right arm (0.3 m) is within reach";
}

TEST(SkeletonSetup, OutlierAndStraightArmFields) {
  const auto s = scenario::parseSkeletonSetup(
      nlohmann::json::parse(R"({"outliers": {"max_speed": 4, "hold_time": 0.2}, "straight_arm": {"below": 0.1}})"), {}, "skeleton");
  EXPECT_DOUBLE_EQ(s.retarget.outliers.max_speed, 4.0);
  EXPECT_DOUBLE_EQ(s.retarget.outliers.hold_time, 0.2);
  EXPECT_DOUBLE_EQ(s.retarget.outliers.bone_tolerance, GateParams{}.bone_tolerance);
  EXPECT_DOUBLE_EQ(s.retarget.straight_below, 0.1);
  EXPECT_EQ(scenario::toJson(scenario::parseSkeletonSetup(scenario::toJson(s), {}, "skeleton")), scenario::toJson(s));
  auto error = [](const char* text) {
    try {
      scenario::parseSkeletonSetup(nlohmann::json::parse(text), {}, "skeleton");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error(R"({"outliers": {"max_speed": 0}})"), "skeleton.outliers.max_speed: must be > 0");
  EXPECT_EQ(error(R"({"outliers": {"bone_window": 0}})"), "skeleton.outliers.bone_window: expected an integer in [1, 1000]");
  EXPECT_EQ(error(R"({"outliers": {"speed": 1}})"), "skeleton.outliers.speed: unknown field");
  EXPECT_EQ(error(R"({"straight_arm": {"below": 0.5, "above": 0.3}})"), "skeleton.straight_arm: above must be >= below");
}

namespace {

// How far the robot's upper arms roll while the demo robot follows 10 s of a noisy straight-arm
// T-pose (arms `drop` [rad] below horizontal, noise_amplitude peak to peak on every keypoint's
// coordinates, 30 Hz frames, 120 Hz control), driven as the server's
// skeleton driver does it: the four multi-point targets, the hand tasks in line with the forearm.
// The roll is measured on the robot: the angle of the elbow's flexion axis (arm_*_4_joint) about
// the upper arm (shoulder → elbow), against the torso's forward axis — the direction the elbow
// bends. (At 90° of abduction arm_*_1_joint and arm_*_3_joint turn about the same axis, so the
// joints can trade angle without the arm moving; the roll is what the arm shows.)
struct RollRange {
  double arm = 0.0;     // the largest range of the two arms' roll [rad]
  double joints = 0.0;  // the largest range of arm_*_3_joint [rad], for the record
};

RollRange upperArmRollRange(const RetargetConfig& cfg, double drop, double noise_amplitude) {
  const scenario::Scenario sc = test::demoScenario();
  auto c = scenario::buildController(sc);
  const model::RobotModel& m = c->model();
  const kinematics::KinematicsData home = c->kinematics();
  Retargeter rt(m, cfg);
  auto& task = dynamic_cast<tasks::MultiPointTask&>(*c->stack().find("skeleton"));
  tasks::FrameTask* hands[2] = {&test::frameTask(*c, "left_wrist"), &test::frameTask(*c, "right_wrist")};
  const char* names[2][2] = {{"left_elbow", "left_wrist"}, {"right_elbow", "right_wrist"}};
  const char* sides[2] = {"left", "right"};
  int roll_q[2], flex_joint[2], shoulder[2], elbow[2], wrist_link[2];
  for (int a = 0; a < 2; ++a) {
    const std::string side = sides[a];
    roll_q[a] = m.qIndex("arm_" + side + "_3_joint");
    flex_joint[a] = m.jointIndex("arm_" + side + "_4_joint");
    shoulder[a] = m.requireLink("arm_" + side + "_1_link");
    elbow[a] = m.requireLink("arm_" + side + "_4_link");
    wrist_link[a] = m.requireLink("arm_" + side + "_7_link");
  }
  auto roll = [&](int a) {
    const auto& X = c->kinematics().X_WL;
    const model::Joint& j = m.joints[static_cast<std::size_t>(flex_joint[a])];
    const Eigen::Vector3d axis = X[static_cast<std::size_t>(j.parent_link)].linear() * (j.X_PJ.linear() * j.axis);
    const Eigen::Vector3d u = (X[static_cast<std::size_t>(elbow[a])].translation() - X[static_cast<std::size_t>(shoulder[a])].translation()).normalized();
    const Eigen::Vector3d ref = Eigen::Vector3d::UnitX() - u.x() * u, ax = axis - axis.dot(u) * u;
    return std::atan2(ref.cross(ax).dot(u), ref.dot(ax));
  };
  double lo[2][2] = {{1e9, 1e9}, {1e9, 1e9}}, hi[2][2] = {{-1e9, -1e9}, {-1e9, -1e9}};
  std::uint32_t seed = 5;
  auto noise = [&] { seed = seed * 1664525u + 1013904223u; return (static_cast<double>(seed >> 8) / 16777216.0 - 0.5) * noise_amplitude; };
  const Eigen::Vector3d dl(0, std::cos(drop), -std::sin(drop)), dr(0, -std::cos(drop), -std::sin(drop));
  Operator op;  // arms straight out to the sides
  op.le = op.ls + 0.3 * dl, op.lw = op.le + 0.25 * dl;
  op.re = op.rs + 0.3 * dr, op.rw = op.re + 0.25 * dr;
  for (int i = 0; i < 330; ++i) {
    BodyPose p = op.pose(i / 30.0);
    for (auto& k : p.joints) k.p += Eigen::Vector3d(noise(), noise(), noise());
    const auto& out = rt.update(p, home);
    for (int a = 0; a < 2; ++a) {
      const ArmTargets& t = out.arms[static_cast<std::size_t>(a)];
      if (!t.elbow || !t.wrist) continue;
      task.setTarget(task.findPoint(names[a][0]), *t.elbow, t.elbow_velocity);
      task.setTarget(task.findPoint(names[a][1]), *t.wrist, t.wrist_velocity);
      const Eigen::Vector3d p_hand = home.X_WL[static_cast<std::size_t>(hands[a]->link())] * hands[a]->frameInLink().translation();
      const double len = (p_hand - home.X_WL[static_cast<std::size_t>(wrist_link[a])].translation()).norm();
      hands[a]->setTargetPosition(*t.wrist + len * (*t.wrist - *t.elbow).normalized(), t.wrist_velocity);
    }
    for (int k = 0; k < 4; ++k) c->tick(1.0 / 120.0);
    if (i < 30) continue;  // the first second: the arms rise into the T-pose
    for (int a = 0; a < 2; ++a) {
      const double v[2] = {roll(a), c->q()[roll_q[a]]};
      for (int k = 0; k < 2; ++k) lo[a][k] = std::min(lo[a][k], v[k]), hi[a][k] = std::max(hi[a][k], v[k]);
    }
  }
  return {std::max(hi[0][0] - lo[0][0], hi[1][0] - lo[1][0]), std::max(hi[0][1] - lo[0][1], hi[1][1] - lo[1][1])};
}

}  // namespace

TEST(Retargeter, StraightArmTPoseHoldsTheUpperArmRoll) {
  // Arms 10° below horizontal (the demo robot's shoulder abducts to 1.6 rad, just past 90°: at
  // exactly 90° it sits on that limit) with ±5 mm of tracker noise.
  const RollRange held = upperArmRollRange(RetargetConfig{}, 0.17, 0.01);
  RetargetConfig free_plane;
  free_plane.straight_below = free_plane.straight_above = 0.0;  // follow the tracker's plane however straight
  const RollRange followed = upperArmRollRange(free_plane, 0.17, 0.01);
  std::printf("upper-arm roll over 10 s of a straight T-pose: held plane %.3f rad (arm_*_3_joint %.3f), tracker plane %.3f rad (%.3f)\n",
              held.arm, held.joints, followed.arm, followed.joints);
  EXPECT_LT(held.arm, 0.1) << "the upper-arm roll over 10 s of a straight-arm T-pose [rad]";
  EXPECT_LT(held.joints, 0.2) << "and arm_*_3_joint";
  EXPECT_GT(followed.arm, 5.0 * held.arm) << "the noise's bending plane is what turns the roll";
}
