#pragma once
// Synthetic camera images of an AprilTag at a known pose, for tests, benchmarks and
// capstack-tag-sequence: the family's pattern (apriltag_to_image) upscaled, warped with the
// homography of the pose through the camera's intrinsics onto a supersampled canvas, averaged
// down, with Gaussian noise. Distortion is not rendered.

#include "capstack/perception/camera.hpp"

#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace capstack::perception {

struct RenderOptions {
  int supersample = 4;      // canvas pixels per image pixel (each axis)
  int pattern_scale = 32;   // pattern pixels are upscaled to this many source pixels
  double noise_sigma = 2.0; // Gaussian noise [grey levels]
  int background = 160;     // grey level around the tag
  int white = 235, black = 20;
  std::uint64_t seed = 1;
};

struct RenderedTag {
  int id = 0;
  double size = 0.16;  // [m]
  Eigen::Isometry3d X_CT = Eigen::Isometry3d::Identity();
};

// An 8-bit grey image of camera.width × camera.height showing `tags` (drawn in order).
cv::Mat renderTags(const CameraConfig& camera, const std::vector<RenderedTag>& tags, const RenderOptions& options = {},
                   const std::string& family = "tag36h11");

}  // namespace capstack::perception
