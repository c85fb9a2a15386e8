#pragma once
// One camera frame in, tag poses out: detection, pose per tag (with the previous pose of the same
// tag in the same camera deciding planar ambiguities) and the object map. Everything here is in
// the camera frame; the caller moves results to the world with the camera's pose at capture time.
// Not thread-safe: one pipeline per worker thread. Each camera gets its own detector, with the
// settings resolved for its image size (PerceptionConfig::detectorFor).

#include "capstack/perception/perception_config.hpp"
#include "capstack/perception/tag_detector.hpp"
#include "capstack/perception/tag_pose.hpp"

#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace capstack::perception {

struct TagObservation {
  TagDetection detection;
  bool has_pose = false;
  TagPose pose;                        // camera frame, when has_pose
  const ObjectSpec* object = nullptr;  // from the object map, or null
};

struct FrameResult {
  std::string camera;
  int width = 0, height = 0;
  double detect_seconds = 0.0, pose_seconds = 0.0;
  std::vector<TagObservation> tags;
};

class MarkerPipeline {
 public:
  explicit MarkerPipeline(const PerceptionConfig& config);
  const PerceptionConfig& config() const { return config_; }

  // `grey` CV_8UC1 from camera `camera` (must be configured and of its size; throws
  // std::invalid_argument otherwise). `now` [s, monotonic] expires previous poses after
  // tracking.reset_after.
  void process(const std::string& camera, const cv::Mat& grey, double now, FrameResult& out);

 private:
  struct Previous {
    Eigen::Isometry3d X_CT;
    double seen = 0.0;
  };
  const PerceptionConfig& config_;
  std::map<std::string, std::unique_ptr<TagDetector>> detectors_;  // per camera (its size and min_tag_pixels), made at first use
  std::vector<TagDetection> detections_;
  std::map<std::pair<std::string, int>, Previous> previous_;
};

}  // namespace capstack::perception
