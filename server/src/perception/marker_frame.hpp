#pragma once
// One processed camera frame on its way from the marker worker to the control loop: the tags the
// worker found and their poses in the camera frame. The loop moves them to the world with the
// camera's pose (a link camera through the kinematics of the current tick) and feeds the object
// map: obstacles into the collision matrix, gaze and grasp targets into their tasks.

#include "capstack/perception/tag_pose.hpp"

#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <vector>

namespace capstack::server {

struct MarkerTag {
  int id = -1;
  double margin = 0.0;
  perception::Corners corners{};  // AprilTag pixel convention
  bool has_pose = false;
  Eigen::Isometry3d X_CT = Eigen::Isometry3d::Identity();
  double error = 0.0;  // reprojection RMS [px]
};

struct MarkerFrame {
  std::string camera;
  std::uint64_t seq = 0;        // frames processed for this camera so far
  double stamp = 0.0;           // capture time [Unix s]; the receive time when the sender gave none
  bool stamped = false;         // the sender gave the capture time
  int width = 0, height = 0;
  double detect_seconds = 0.0;  // detection + pose
  std::string error;            // non-empty: the frame could not be used (undecodable, wrong size)
  std::string error_code;       // with error: invalid_image, image_too_large, image_size_mismatch, capture_error
  std::vector<MarkerTag> tags;
};

}  // namespace capstack::server
