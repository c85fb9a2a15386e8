#include "capstack/retargeting/body_pose.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace capstack::retargeting {
namespace {

constexpr std::array<const char*, kBodyJointCount> kJointNames = {
    "nose", "left_ear", "right_ear", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "left_hip", "right_hip"};

// Index of every canonical joint in each format (-1: the format has none; hips of BODY_25 and
// Kinect are real joints). Order as BodyJoint.
constexpr std::array<int, kBodyJointCount> kMediaPipe = {0, 7, 8, 11, 12, 13, 14, 15, 16, 23, 24};
constexpr std::array<int, kBodyJointCount> kCoco = {0, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
constexpr std::array<int, kBodyJointCount> kBody25 = {0, 18, 17, 5, 2, 6, 3, 7, 4, 12, 9};
constexpr std::array<int, kBodyJointCount> kKinect = {3, -1, -1, 4, 8, 5, 9, 6, 10, 12, 16};

const std::array<int, kBodyJointCount>& indexMap(SkeletonFormat f) {
  switch (f) {
    case SkeletonFormat::MediaPipePose: return kMediaPipe;
    case SkeletonFormat::Coco17: return kCoco;
    case SkeletonFormat::Body25: return kBody25;
    case SkeletonFormat::KinectV2: return kKinect;
  }
  return kMediaPipe;
}

BodyJoint mirrored(BodyJoint j) {
  switch (j) {
    case BodyJoint::LeftEar: return BodyJoint::RightEar;
    case BodyJoint::RightEar: return BodyJoint::LeftEar;
    case BodyJoint::LeftShoulder: return BodyJoint::RightShoulder;
    case BodyJoint::RightShoulder: return BodyJoint::LeftShoulder;
    case BodyJoint::LeftElbow: return BodyJoint::RightElbow;
    case BodyJoint::RightElbow: return BodyJoint::LeftElbow;
    case BodyJoint::LeftWrist: return BodyJoint::RightWrist;
    case BodyJoint::RightWrist: return BodyJoint::LeftWrist;
    case BodyJoint::LeftHip: return BodyJoint::RightHip;
    case BodyJoint::RightHip: return BodyJoint::LeftHip;
    default: return j;
  }
}

}  // namespace

const char* toString(BodyJoint j) { return kJointNames[static_cast<std::size_t>(j)]; }

std::optional<BodyJoint> bodyJointFromName(std::string_view name) {
  for (int i = 0; i < kBodyJointCount; ++i)
    if (name == kJointNames[static_cast<std::size_t>(i)]) return static_cast<BodyJoint>(i);
  return std::nullopt;
}

const char* toString(SkeletonFormat f) {
  switch (f) {
    case SkeletonFormat::MediaPipePose: return "mediapipe_pose";
    case SkeletonFormat::Coco17: return "coco17";
    case SkeletonFormat::Body25: return "body25";
    case SkeletonFormat::KinectV2: return "kinect_v2";
  }
  return "mediapipe_pose";
}

std::optional<SkeletonFormat> skeletonFormatFromName(std::string_view name) {
  for (const SkeletonFormat f : {SkeletonFormat::MediaPipePose, SkeletonFormat::Coco17, SkeletonFormat::Body25, SkeletonFormat::KinectV2})
    if (name == toString(f)) return f;
  return std::nullopt;
}

int keypointCount(SkeletonFormat f) {
  switch (f) {
    case SkeletonFormat::MediaPipePose: return 33;
    case SkeletonFormat::Coco17: return 17;
    case SkeletonFormat::Body25: return 25;
    case SkeletonFormat::KinectV2: return 25;
  }
  return 0;
}

AxisConvention defaultAxes(SkeletonFormat f) {
  // Operator facing the camera: their forward points back at the camera.
  switch (f) {
    case SkeletonFormat::KinectV2: return {Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitZ()};
    default: return {-Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitZ()};
  }
}

AxisConvention makeAxisConvention(const Eigen::Vector3d& up, const Eigen::Vector3d& forward) {
  if (!up.allFinite() || !forward.allFinite() || up.norm() < 1e-9 || forward.norm() < 1e-9)
    throw std::invalid_argument("axis convention: up and forward must be non-zero vectors");
  const Eigen::Vector3d u = up.normalized(), f = forward.normalized();
  if (std::abs(u.dot(f)) > 1e-6) throw std::invalid_argument("axis convention: up and forward must be orthogonal");
  return {u, f};
}

Eigen::Vector3d toCanonical(const Eigen::Vector3d& p, const AxisConvention& axes, bool mirror) {
  const Eigen::Vector3d left = axes.up.cross(axes.forward);
  Eigen::Vector3d c(axes.forward.dot(p), left.dot(p), axes.up.dot(p));
  if (mirror) c.y() = -c.y();
  return c;
}

BodyPose fromKeypoints(SkeletonFormat format, std::span<const Eigen::Vector3d> points, std::span<const double> confidence,
                       const AxisConvention& axes, bool mirror, double capture_time) {
  const int n = keypointCount(format);
  if (static_cast<int>(points.size()) != n)
    throw std::invalid_argument(std::string(toString(format)) + ": expected " + std::to_string(n) + " keypoints, got " +
                                std::to_string(points.size()));
  if (!confidence.empty() && confidence.size() != points.size())
    throw std::invalid_argument(std::string(toString(format)) + ": confidence must have one value per keypoint");
  BodyPose pose;
  pose.capture_time = capture_time;
  const auto& map = indexMap(format);
  for (int j = 0; j < kBodyJointCount; ++j) {
    const int i = map[static_cast<std::size_t>(j)];
    if (i < 0) continue;
    const Eigen::Vector3d& p = points[static_cast<std::size_t>(i)];
    if (!p.allFinite()) throw std::invalid_argument(std::string(toString(format)) + ": keypoint " + std::to_string(i) + " is not finite");
    double c = confidence.empty() ? 1.0 : confidence[static_cast<std::size_t>(i)];
    if (!std::isfinite(c)) c = 0.0;
    const BodyJoint dest = mirror ? mirrored(static_cast<BodyJoint>(j)) : static_cast<BodyJoint>(j);
    pose[dest] = {toCanonical(p, axes, mirror), std::clamp(c, 0.0, 1.0)};
  }
  return pose;
}

BodyPose fromNamedJoints(std::span<const std::string> names, std::span<const Eigen::Vector3d> points,
                         std::span<const double> confidence, const AxisConvention& axes, bool mirror, double capture_time) {
  if (names.size() != points.size() || (!confidence.empty() && confidence.size() != points.size()))
    throw std::invalid_argument("joints: one name, one point and (optionally) one confidence per joint");
  BodyPose pose;
  pose.capture_time = capture_time;
  std::array<bool, kBodyJointCount> seen{};
  for (std::size_t i = 0; i < names.size(); ++i) {
    const auto j = bodyJointFromName(names[i]);
    if (!j) throw std::invalid_argument("joints: unknown joint '" + names[i] + "' (known: " + jointNameList() + ")");
    if (seen[static_cast<std::size_t>(*j)]) throw std::invalid_argument("joints: '" + names[i] + "' given twice");
    seen[static_cast<std::size_t>(*j)] = true;
    if (!points[i].allFinite()) throw std::invalid_argument("joints: '" + names[i] + "' is not finite");
    double c = confidence.empty() ? 1.0 : confidence[i];
    if (!std::isfinite(c)) c = 0.0;
    const BodyJoint dest = mirror ? mirrored(*j) : *j;
    pose[dest] = {toCanonical(points[i], axes, mirror), std::clamp(c, 0.0, 1.0)};
  }
  return pose;
}

std::string jointNameList() {
  std::string s;
  for (const char* n : kJointNames) {
    if (!s.empty()) s += ", ";
    s += n;
  }
  return s;
}

}  // namespace capstack::retargeting
