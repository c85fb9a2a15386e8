#pragma once
// A human body pose in one canonical form, from the keypoint formats body trackers produce.
// Canonical frame: x forward (out of the operator's chest), y to the operator's left, z up, metres.

#include <Eigen/Geometry>

#include <array>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace capstack::retargeting {

enum class BodyJoint { Nose, LeftEar, RightEar, LeftShoulder, RightShoulder, LeftElbow, RightElbow,
                       LeftWrist, RightWrist, LeftHip, RightHip };
inline constexpr int kBodyJointCount = 11;
const char* toString(BodyJoint j);
std::optional<BodyJoint> bodyJointFromName(std::string_view name);  // "left_wrist", ...

struct Keypoint {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  double confidence = 0.0;  // 0..1; 0 = missing
};

struct BodyPose {
  std::array<Keypoint, kBodyJointCount> joints{};
  double capture_time = 0.0;  // [s], the source's clock
  const Keypoint& operator[](BodyJoint j) const { return joints[static_cast<std::size_t>(j)]; }
  Keypoint& operator[](BodyJoint j) { return joints[static_cast<std::size_t>(j)]; }
};

enum class SkeletonFormat {
  MediaPipePose,  // 33 world landmarks, origin between the hips; camera-like axes (y down)
  Coco17,         // COCO-17 keypoints lifted to 3-D, camera axes (x right, y down, z into the scene)
  Body25,         // OpenPose BODY_25 lifted to 3-D, camera axes
  KinectV2,       // 25 Kinect v2 body joints, camera space (x sensor-left, y up, z out of the sensor)
};
const char* toString(SkeletonFormat f);
std::optional<SkeletonFormat> skeletonFormatFromName(std::string_view name);
int keypointCount(SkeletonFormat f);

// The source's axes: which source direction is the operator's up and which is their forward.
// Both unit and orthogonal (checked by makeAxisConvention).
struct AxisConvention {
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d forward = Eigen::Vector3d::UnitX();
};
// The convention a format's trackers use for an operator facing the camera.
AxisConvention defaultAxes(SkeletonFormat f);
// Throws std::invalid_argument unless up and forward are non-zero and orthogonal (normalised here).
AxisConvention makeAxisConvention(const Eigen::Vector3d& up, const Eigen::Vector3d& forward);

// Convert one frame. `points` has keypointCount(format) entries; `confidence` is empty (all 1)
// or of the same size. mirror: the image was mirrored (selfie view) — swaps left and right.
// Throws std::invalid_argument on a size mismatch or non-finite coordinates.
BodyPose fromKeypoints(SkeletonFormat format, std::span<const Eigen::Vector3d> points,
                       std::span<const double> confidence, const AxisConvention& axes, bool mirror,
                       double capture_time);

// The generic named-joint format: names as bodyJointFromName ("left_wrist", ...), each at most
// once; joints not given are missing (confidence 0). Throws std::invalid_argument on an unknown or
// repeated name, a size mismatch or non-finite coordinates.
BodyPose fromNamedJoints(std::span<const std::string> names, std::span<const Eigen::Vector3d> points,
                         std::span<const double> confidence, const AxisConvention& axes, bool mirror,
                         double capture_time);
std::string jointNameList();  // "nose, left_ear, ..." for error messages

// Rotate a point from the source's axes into the canonical frame (and mirror it).
Eigen::Vector3d toCanonical(const Eigen::Vector3d& p, const AxisConvention& axes, bool mirror);

}  // namespace capstack::retargeting
