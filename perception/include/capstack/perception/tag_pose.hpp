#pragma once
// A tag's pose in the camera frame from its four detected corners.
//
// Conventions: the tag frame T has its origin at the tag centre, x to the right and y up as the
// pattern is printed, z out of the printed face (towards a camera that sees it). The corners come
// in AprilTag's pixel convention and are moved by −½ px to OpenCV's (pixel centres at integers)
// before the intrinsics are used, then undistorted. solvePnPGeneric(SOLVEPNP_IPPE_SQUARE) gives
// the two poses of the planar ambiguity; the one consistent with the previous pose is kept.

#include "capstack/perception/camera.hpp"

#include <Eigen/Geometry>

#include <array>
#include <optional>

namespace capstack::perception {

using Corners = std::array<std::array<double, 2>, 4>;

struct TagPose {
  Eigen::Isometry3d X_CT = Eigen::Isometry3d::Identity();
  double error = 0.0;            // RMS reprojection error of the chosen solution [px]
  Eigen::Isometry3d alternative = Eigen::Isometry3d::Identity();  // the other IPPE solution
  double alternative_error = 0;  // its RMS error [px]
  bool used_previous = false;    // the previous pose decided between the two solutions
};

struct PoseOptions {
  // The previous pose decides only when both solutions reproject within this factor (plus 0.5 px)
  // of each other: a clearly better fit always wins.
  double ambiguity_ratio = 4.0;
};

// `corners` in AprilTag convention and order (TagDetection::corners); `size` the edge of the
// black square [m]. Returns nullopt when the corners are degenerate or no solution was found.
std::optional<TagPose> estimateTagPose(const Corners& corners, double size, const CameraConfig& camera,
                                       const std::optional<Eigen::Isometry3d>& previous = std::nullopt,
                                       const PoseOptions& options = {});

// Project the tag's corners for pose X_CT through the camera (distortion included), in AprilTag's
// pixel convention and order: the inverse of what estimateTagPose consumes.
Corners projectTagCorners(const Eigen::Isometry3d& X_CT, double size, const CameraConfig& camera);

}  // namespace capstack::perception
