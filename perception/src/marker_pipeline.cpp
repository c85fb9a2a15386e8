#include "capstack/perception/marker_pipeline.hpp"

#include <chrono>
#include <stdexcept>

namespace capstack::perception {

namespace {
double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

MarkerPipeline::MarkerPipeline(const PerceptionConfig& config) : config_(config) {}

void MarkerPipeline::process(const std::string& camera_name, const cv::Mat& grey, double now, FrameResult& out) {
  const CameraConfig* camera = config_.camera(camera_name);
  if (!camera) throw std::invalid_argument("unknown camera '" + camera_name + "'");
  if (grey.cols != camera->width || grey.rows != camera->height)
    throw std::invalid_argument("camera '" + camera_name + "' is configured for " + std::to_string(camera->width) + "x" +
                                std::to_string(camera->height) + ", the image is " + std::to_string(grey.cols) + "x" +
                                std::to_string(grey.rows));
  out.camera = camera_name;
  out.width = grey.cols;
  out.height = grey.rows;
  out.tags.clear();
  const auto t0 = std::chrono::steady_clock::now();
  auto& detector = detectors_[camera_name];
  if (!detector) detector = std::make_unique<TagDetector>(config_.detectorFor(*camera));
  detector->detect(grey, detections_);
  out.detect_seconds = since(t0);
  const auto t1 = std::chrono::steady_clock::now();
  for (const TagDetection& d : detections_) {
    TagObservation obs;
    obs.detection = d;
    obs.object = config_.objectForTag(d.id);
    if (!obs.object && config_.ignore_unknown_tags) continue;
    const auto key = std::make_pair(camera_name, d.id);
    std::optional<Eigen::Isometry3d> previous;
    if (const auto it = previous_.find(key); it != previous_.end() && now - it->second.seen <= config_.tracking.reset_after)
      previous = it->second.X_CT;
    if (auto pose = estimateTagPose(d.corners, config_.tagSize(d.id), *camera, previous, config_.pose);
        pose && pose->error <= config_.max_reprojection_error) {
      obs.has_pose = true;
      obs.pose = *pose;
      previous_[key] = {pose->X_CT, now};
    }
    out.tags.push_back(obs);
  }
  out.pose_seconds = since(t1);
}

}  // namespace capstack::perception
