// Marker pose accuracy on synthetic images the test renders itself (tag pattern → homography of a
// known pose through the intrinsics → supersampled canvas → averaged down + noise), the pixel
// convention, undistortion and the planar-ambiguity handling.
#include "capstack/perception/marker_pipeline.hpp"
#include "capstack/perception/tag_pose.hpp"
#include "capstack/perception/tag_render.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

using namespace capstack;
using namespace capstack::perception;

namespace {

constexpr double kTag = 0.16;
constexpr double kDeg = M_PI / 180.0;

CameraConfig testCamera() {
  CameraConfig c;
  c.name = "test";
  c.width = 640;
  c.height = 480;
  c.K = {600.0, 600.0, 319.5, 239.5};
  return c;
}

// A tag at distance z facing the camera, turned by `yaw` about the camera's y and `pitch` about x.
Eigen::Isometry3d tagPose(const Eigen::Vector3d& p_C, double yaw, double pitch, double roll = 0.0) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = p_C;
  X.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix() *
               Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();  // frontal: tag z towards the camera, y up
  return X;
}

double angleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) { return Eigen::AngleAxisd(a.transpose() * b).angle() / kDeg; }

struct Errors {
  double translation_mm = 0.0, rotation_deg = 0.0;
};

PerceptionConfig config() {
  PerceptionConfig c;
  c.cameras.push_back(testCamera());
  c.default_tag_size = kTag;
  // The settings the accuracy table of docs/markers.md is measured with (the default for 640x480
  // is decimation 1 without edge refinement: see docs/markers.md, "Detector settings").
  c.detector.decimate = 2.0;
  return c;
}

}  // namespace

TEST(MarkersPose, FrontalTagCornersFollowAprilTagOrderAndTheHalfPixelShift) {
  const PerceptionConfig cfg = config();
  const auto& cam = cfg.cameras[0];
  const Eigen::Isometry3d X = tagPose({0.0, 0.0, 0.8}, 0.0, 0.0);
  RenderOptions ro;
  ro.noise_sigma = 0.0;
  TagDetector det(cfg.detector);
  std::vector<TagDetection> out;
  det.detect(renderTags(cam, {{7, kTag, X}}, ro), out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].id, 7);
  const Corners expected = projectTagCorners(X, kTag, cam);
  // Bottom-left first: small x, large y in the image.
  EXPECT_LT(out[0].corners[0][0], out[0].corners[1][0]);
  EXPECT_GT(out[0].corners[0][1], out[0].corners[3][1]);
  for (std::size_t k = 0; k < 4; ++k)
    for (std::size_t a = 0; a < 2; ++a) EXPECT_NEAR(out[0].corners[k][a], expected[k][a], 0.25) << "corner " << k;
  // The tag is centred on the principal point, (319.5, 239.5) in OpenCV's convention, (320, 240) in
  // AprilTag's: half a pixel off would mean a convention mix-up.
  double mx = 0.0, my = 0.0;
  for (const auto& c : out[0].corners) {
    mx += c[0] / 4;
    my += c[1] / 4;
  }
  // (libapriltag 3.3 itself is biased by about −0.05, −0.15 px on such renders; docs/markers.md.)
  EXPECT_NEAR(mx, 320.0, 0.25);
  EXPECT_NEAR(my, 240.0, 0.25);
}

TEST(MarkersPose, AccuracyAtHalfOneAndTwoMetres) {
  const PerceptionConfig cfg = config();
  const auto& cam = cfg.cameras[0];
  TagDetector det(cfg.detector);
  std::vector<TagDetection> out;
  std::uint64_t seed = 11;
  for (const double z : {0.5, 1.0, 2.0}) {
    Errors worst;
    // Poses across the image with tilts of 10–40°, as a tag held in front of a camera would be.
    const Eigen::Isometry3d poses[] = {tagPose({0.0, 0.0, z}, 20 * kDeg, 10 * kDeg),
                                       tagPose({0.12 * z, -0.08 * z, z}, -30 * kDeg, 15 * kDeg, 30 * kDeg),
                                       tagPose({-0.15 * z, 0.1 * z, z}, 10 * kDeg, -35 * kDeg, -60 * kDeg),
                                       tagPose({0.05 * z, 0.12 * z, z}, 40 * kDeg, 0.0, 90 * kDeg)};
    for (const auto& X : poses) {
      RenderOptions ro;
      ro.seed = seed++;
      det.detect(renderTags(cam, {{3, kTag, X}}, ro), out);
      ASSERT_EQ(out.size(), 1u) << "z = " << z;
      const auto pose = estimateTagPose(out[0].corners, kTag, cam);
      ASSERT_TRUE(pose.has_value());
      worst.translation_mm = std::max(worst.translation_mm, (pose->X_CT.translation() - X.translation()).norm() * 1e3);
      worst.rotation_deg = std::max(worst.rotation_deg, angleDeg(pose->X_CT.linear(), X.linear()));
    }
    std::printf("[ pose     ] z = %.1f m: worst translation error %.2f mm, rotation error %.3f deg\n", z, worst.translation_mm,
                worst.rotation_deg);
    if (z <= 1.0) {
      EXPECT_LT(worst.translation_mm, 2.0) << "z = " << z;
      EXPECT_LT(worst.rotation_deg, 1.0) << "z = " << z;
    } else {
      EXPECT_LT(worst.translation_mm, 5.0) << "z = " << z;
      EXPECT_LT(worst.rotation_deg, 2.0) << "z = " << z;
    }
  }
}

TEST(MarkersPose, UndistortsCorners) {
  CameraConfig cam = testCamera();
  cam.distortion = {-0.28, 0.09, 0.001, -0.0005, -0.01};
  const Eigen::Isometry3d X = tagPose({0.25, 0.15, 0.9}, 25 * kDeg, -10 * kDeg, 15 * kDeg);
  const Corners distorted = projectTagCorners(X, kTag, cam);
  const auto pose = estimateTagPose(distorted, kTag, cam);
  ASSERT_TRUE(pose.has_value());
  EXPECT_LT((pose->X_CT.translation() - X.translation()).norm(), 1e-5);
  EXPECT_LT(angleDeg(pose->X_CT.linear(), X.linear()), 1e-3);
  CameraConfig ignoring = cam;
  ignoring.distortion.clear();
  const auto wrong = estimateTagPose(distorted, kTag, ignoring);
  ASSERT_TRUE(wrong.has_value());
  EXPECT_GT((wrong->X_CT.translation() - X.translation()).norm(), 5e-3) << "the distortion matters at this pose";
}

TEST(MarkersPose, KeepsBothSolutionsAndFollowsThePreviousPose) {
  const CameraConfig cam = testCamera();
  // Exact corners: the true pose fits best; the mirrored one is the alternative.
  const Eigen::Isometry3d X = tagPose({0.1, 0.0, 1.5}, 12 * kDeg, 0.0);
  const Corners c = projectTagCorners(X, kTag, cam);
  const auto best = estimateTagPose(c, kTag, cam);
  ASSERT_TRUE(best.has_value());
  EXPECT_LT(angleDeg(best->X_CT.linear(), X.linear()), 0.01);
  EXPECT_FALSE(best->used_previous);
  // A previous pose close to the mirror solution picks the mirror while the fits are ambiguous.
  const Eigen::Isometry3d mirror = tagPose({0.1, 0.0, 1.5}, -12 * kDeg, 0.0);
  PoseOptions loose;
  loose.ambiguity_ratio = 1e6;
  const auto followed = estimateTagPose(c, kTag, cam, mirror, loose);
  ASSERT_TRUE(followed.has_value());
  EXPECT_TRUE(followed->used_previous);
  EXPECT_GT(angleDeg(followed->X_CT.linear(), X.linear()), 10.0) << "the other IPPE solution";
  EXPECT_GT(followed->error, best->error);
}

TEST(MarkersPose, NoFlipOnANearlyFrontalTagOver100Frames) {
  PerceptionConfig cfg = config();
  MarkerPipeline pipeline(cfg);
  FrameResult result;
  int flipped = 0, naive_flipped = 0, decided = 0;
  double worst = 0.0;
  for (int f = 0; f < 100; ++f) {
    // A tag 1.6 m away, nearly frontal (tilts of 2–7°), drifting across the image: the two IPPE
    // solutions (tilted one way or the mirror way) fit the noisy corners about equally well.
    const double s = f / 99.0;
    const Eigen::Isometry3d X = tagPose({-0.2 + 0.4 * s, 0.05 * std::sin(6 * s), 1.6}, (6 - 4 * s) * kDeg, 3 * std::cos(5 * s) * kDeg);
    RenderOptions ro;
    ro.supersample = 3;
    ro.seed = 1000 + static_cast<std::uint64_t>(f);
    pipeline.process("test", renderTags(cfg.cameras[0], {{5, kTag, X}}, ro), 0.1 * f, result);
    ASSERT_EQ(result.tags.size(), 1u) << "frame " << f;
    ASSERT_TRUE(result.tags[0].has_pose) << "frame " << f;
    const TagPose& p = result.tags[0].pose;
    const double chosen = angleDeg(p.X_CT.linear(), X.linear()), other = angleDeg(p.alternative.linear(), X.linear());
    worst = std::max(worst, chosen);
    // Flipped: the other solution is the one near the truth.
    if (chosen > other) ++flipped;
    const bool best_is_chosen = p.error <= p.alternative_error;
    if ((best_is_chosen ? chosen : other) > (best_is_chosen ? other : chosen)) ++naive_flipped;
    if (p.used_previous) ++decided;
  }
  std::printf("[ flips    ] 100 frames: %d flipped (worst rotation error %.2f deg; the previous pose decided %d times); "
              "best fit alone: %d flipped\n", flipped, worst, decided, naive_flipped);
  EXPECT_EQ(flipped, 0);
}
