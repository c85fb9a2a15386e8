// Skeleton retargeting: formats and axes, the torso frame, scaling, mirror, gating, filter.
#include "capstack/retargeting/body_pose.hpp"
#include "capstack/retargeting/retargeter.hpp"
#include "capstack/scenario/skeleton_setup.hpp"
#include "test_paths.hpp"

#include <gtest/gtest.h>

#include <cmath>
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
  EXPECT_TRUE(out.arms[0].elbow->isApprox(ls + Eigen::Vector3d(lu, 0, 0), 1e-9)) << out.arms[0].elbow->transpose();
  const double reach = 0.97 * (lu + lf);
  EXPECT_NEAR((*out.arms[0].wrist - ls).norm(), std::min(lu + lf, reach), 1e-9) << "scaled to the robot's forearm, clamped to its reach";
  EXPECT_GT((*out.arms[0].wrist - ls).normalized().x(), 0.999);
  EXPECT_GT((*out.arms[1].elbow - rs).normalized().dot(-Eigen::Vector3d::UnitY()), 0.999);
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
        EXPECT_NEAR(elbow, 0.3 * (lu + lf) / 0.55, 1e-9);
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
