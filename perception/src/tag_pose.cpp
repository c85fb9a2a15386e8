#include "capstack/perception/tag_pose.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include <cmath>

namespace capstack::perception {
namespace {

cv::Matx33d cameraMatrix(const Intrinsics& K) { return {K.fx, 0.0, K.cx, 0.0, K.fy, K.cy, 0.0, 0.0, 1.0}; }

// SOLVEPNP_IPPE_SQUARE's object frame has y down the printed pattern and z into the tag; ours has
// y up and z out of the face: a half turn about x.
const Eigen::Matrix3d kFlipYZ = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();

Eigen::Isometry3d toPose(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d Re;
  cv::cv2eigen(R, Re);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Re * kFlipYZ;
  X.translation() = Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  return X;
}

double rotationAngle(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  return Eigen::AngleAxisd(A.transpose() * B).angle();
}

}  // namespace

std::optional<TagPose> estimateTagPose(const Corners& corners, double size, const CameraConfig& camera,
                                       const std::optional<Eigen::Isometry3d>& previous, const PoseOptions& options) {
  if (!(size > 0.0)) return std::nullopt;
  std::vector<cv::Point2d> image(4);
  for (std::size_t k = 0; k < 4; ++k) {
    if (!std::isfinite(corners[k][0]) || !std::isfinite(corners[k][1])) return std::nullopt;
    // AprilTag: (0,0) is the corner of the first pixel; OpenCV: its centre.
    image[k] = {corners[k][0] - 0.5, corners[k][1] - 0.5};
  }
  const cv::Matx33d K = cameraMatrix(camera.K);
  if (!camera.distortion.empty()) {
    std::vector<cv::Point2d> undistorted;
    cv::undistortPoints(image, undistorted, K, camera.distortion, cv::noArray(), K);
    image = std::move(undistorted);
  }
  const double h = size / 2.0;
  // The order SOLVEPNP_IPPE_SQUARE requires, which is also AprilTag's corner order.
  const std::vector<cv::Point3d> object{{-h, h, 0.0}, {h, h, 0.0}, {h, -h, 0.0}, {-h, -h, 0.0}};
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat errors;
  int n = 0;
  try {
    n = cv::solvePnPGeneric(object, image, K, cv::noArray(), rvecs, tvecs, false, cv::SOLVEPNP_IPPE_SQUARE,
                            cv::noArray(), cv::noArray(), errors);
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
  if (n <= 0) return std::nullopt;
  auto err = [&](int i) { return errors.empty() ? 0.0 : errors.at<double>(i); };
  int best = 0;
  for (int i = 1; i < n; ++i)
    if (err(i) < err(best)) best = i;
  int chosen = best;
  bool used_previous = false;
  if (n == 2 && previous) {
    const int other = 1 - best;
    if (err(other) <= options.ambiguity_ratio * err(best) + 0.5) {
      used_previous = true;
      const Eigen::Isometry3d a = toPose(rvecs[static_cast<std::size_t>(best)], tvecs[static_cast<std::size_t>(best)]);
      const Eigen::Isometry3d b = toPose(rvecs[static_cast<std::size_t>(other)], tvecs[static_cast<std::size_t>(other)]);
      if (rotationAngle(previous->linear(), b.linear()) < rotationAngle(previous->linear(), a.linear())) chosen = other;
    }
  }
  TagPose p;
  p.X_CT = toPose(rvecs[static_cast<std::size_t>(chosen)], tvecs[static_cast<std::size_t>(chosen)]);
  if (p.X_CT.translation().z() <= 0.0) return std::nullopt;  // behind the camera
  p.error = err(chosen);
  p.alternative_error = n == 2 ? err(1 - chosen) : p.error;
  p.alternative = n == 2 ? toPose(rvecs[static_cast<std::size_t>(1 - chosen)], tvecs[static_cast<std::size_t>(1 - chosen)]) : p.X_CT;
  p.used_previous = used_previous;
  return p;
}

Corners projectTagCorners(const Eigen::Isometry3d& X_CT, double size, const CameraConfig& camera) {
  const double h = size / 2.0;
  // AprilTag order in our tag frame (y up): bottom-left, bottom-right, top-right, top-left.
  const Eigen::Vector3d p_T[4] = {{-h, -h, 0.0}, {h, -h, 0.0}, {h, h, 0.0}, {-h, h, 0.0}};
  std::vector<cv::Point3d> pts;
  for (const auto& p : p_T) {
    const Eigen::Vector3d c = X_CT * p;
    pts.emplace_back(c.x(), c.y(), c.z());
  }
  std::vector<cv::Point2d> px;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cameraMatrix(camera.K),
                    camera.distortion.empty() ? cv::Mat() : cv::Mat(camera.distortion), px);
  Corners out;
  for (std::size_t k = 0; k < 4; ++k) out[k] = {px[k].x + 0.5, px[k].y + 0.5};
  return out;
}

}  // namespace capstack::perception
