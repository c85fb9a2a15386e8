#pragma once
// A calibrated camera: pinhole intrinsics, OpenCV distortion coefficients and where the camera
// is. The camera frame C is OpenCV's optical frame (x right, y down, z forward, along the view).
// Extrinsics are either fixed in the robot base (world) frame or attached to a URDF link, in
// which case the camera moves with the link through forward kinematics.

#include "capstack/kinematics/kinematics.hpp"
#include "capstack/model/robot_model.hpp"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

namespace capstack::perception {

struct Intrinsics {
  double fx = 600.0, fy = 600.0;  // focal lengths [px]
  double cx = 319.5, cy = 239.5;  // principal point [px], OpenCV convention (pixel centres at integers)
};

struct CameraConfig {
  std::string name;
  int width = 640, height = 480;     // expected image size [px]; other sizes are rejected
  Intrinsics K;
  std::optional<double> min_tag_pixels;  // this camera's smallest tag [px], over the detector's
  std::vector<double> distortion;    // OpenCV order k1 k2 p1 p2 [k3 [k4 k5 k6]]; empty: none
  std::string link;                  // empty: fixed in the world frame
  int link_index = -1;               // resolved against the robot model
  Eigen::Isometry3d X_PC = Eigen::Isometry3d::Identity();  // camera in its parent (world or link)
};

// Parse one camera from JSON (docs/configuration.md, "perception.cameras"). `model` resolves the
// link (may be null when the camera has no link). Throws std::invalid_argument naming `where`.
CameraConfig parseCamera(const nlohmann::json& j, const model::RobotModel* model, const std::string& where);

// Camera pose in the world: X_PC for a fixed camera, X_WL(q) · X_PC for a link camera (kin must
// hold forward kinematics of the current configuration).
Eigen::Isometry3d cameraPose(const CameraConfig& camera, const kinematics::KinematicsData* kin);

// Orientation of an optical frame at `eye` looking at `target`, image "up" as close to `up` as
// possible. Throws std::invalid_argument when the view is degenerate.
Eigen::Quaterniond lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                          const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());

}  // namespace capstack::perception
