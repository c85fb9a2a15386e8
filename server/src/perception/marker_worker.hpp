#pragma once
// The marker worker: camera frames in (WebSocket binary frames, HTTP posts, an OpenCV capture
// source), detection on its own thread, results out to the control loop's queue. Each camera has
// a one-frame slot: a frame arriving while the previous one waits replaces it (the newest frame
// wins; the replaced one is counted as dropped). The last received image of each camera is kept
// for GET /api/cameras/<camera>/image.

#include "perception/marker_frame.hpp"
#include "state/metrics.hpp"

#include "capstack/perception/marker_pipeline.hpp"

#include <opencv2/core/mat.hpp>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

namespace capstack::server {

class ControlLoop;

struct CameraImage {
  std::shared_ptr<const std::string> bytes;  // PNG or JPEG
  std::string content_type;
  std::uint64_t seq = 0;  // frames received for this camera when it arrived
};

class MarkerWorker {
 public:
  MarkerWorker(const perception::PerceptionConfig& config, ControlLoop& loop, Metrics& metrics);
  ~MarkerWorker();
  MarkerWorker(const MarkerWorker&) = delete;
  MarkerWorker& operator=(const MarkerWorker&) = delete;

  void start();
  void stop();

  // Network threads. An encoded PNG/JPEG image for `camera`; stamp = capture time [Unix s] or
  // nullopt. Returns "" when accepted, else an error code (unknown_camera, invalid_image) and sets
  // `message`.
  std::string offerEncoded(const std::string& camera, std::shared_ptr<const std::string> bytes, std::optional<double> stamp,
                           std::string& message);
  // A decoded frame (BGR or grey) from a local capture source.
  std::string offerImage(const std::string& camera, cv::Mat image, std::optional<double> stamp, std::string& message);

  // A capture source's failure (cannot open, read error): the camera's state shows it and a
  // camera_error event is sent, through the control loop like a frame that could not be used.
  void reportError(const std::string& camera, std::string message);

  std::optional<CameraImage> latestImage(const std::string& camera) const;
  const perception::PerceptionConfig& config() const { return config_; }

 private:
  struct Pending {
    std::shared_ptr<const std::string> bytes;  // encoded, or
    cv::Mat image;                             // decoded
    double stamp = 0.0;
    bool stamped = false;
  };
  struct Slot {
    std::optional<Pending> pending;
    std::uint64_t received = 0, processed = 0;
    double last_preview = -1e9;  // when a captured frame was last encoded for the preview [s]
  };

  std::string offer(const std::string& camera, Pending p, std::string& message);
  void run();

  const perception::PerceptionConfig& config_;
  ControlLoop& loop_;
  Metrics& metrics_;
  perception::MarkerPipeline pipeline_;  // worker thread only
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::map<std::string, Slot> slots_;
  std::map<std::string, CameraImage> images_;
  std::size_t next_camera_ = 0;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace capstack::server
