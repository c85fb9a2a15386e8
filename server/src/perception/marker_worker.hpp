#pragma once
// The marker worker: camera frames in (WebSocket binary frames, HTTP posts, an OpenCV capture
// source), headers checked on arrival, decoding and detection on one thread per camera, results
// out to the control loop's queue. Each camera has a one-frame slot: a frame arriving while the
// previous one waits replaces it (the newest frame wins; the replaced one is counted as dropped).
// The last good image of each camera is kept for GET /api/cameras/<camera>/image.

#include "perception/marker_frame.hpp"
#include "state/metrics.hpp"

#include "capstack/perception/image_header.hpp"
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
#include <vector>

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
  // nullopt. Its header is read here (perception/image_header.hpp), nothing is decoded. Returns
  // "" when accepted, else an error code (unknown_camera, invalid_image, image_too_large,
  // image_size_mismatch) and sets `message`; a refused image of a known camera is also that
  // camera's error (state, camera_error event).
  std::string offerEncoded(const std::string& camera, std::shared_ptr<const std::string> bytes, std::optional<double> stamp,
                           std::string& message);
  // A decoded frame (BGR or grey) from a local capture source.
  std::string offerImage(const std::string& camera, cv::Mat image, std::optional<double> stamp, std::string& message);

  // A camera's failure (a refused image, a capture source that cannot be opened or read): the
  // camera's state shows it and a camera_error event is sent, through the control loop like a
  // frame that could not be used.
  void reportError(const std::string& camera, std::string code, std::string message);

  // The camera's last image that was decoded and detected on (an image that could not be used
  // never replaces it).
  std::optional<CameraImage> latestImage(const std::string& camera) const;
  const perception::PerceptionConfig& config() const { return config_; }

 private:
  struct Pending {
    std::shared_ptr<const std::string> bytes;  // encoded (header checked), or
    perception::ImageHeader header;
    const char* content_type = nullptr;
    cv::Mat image;                             // decoded
    double stamp = 0.0;
    bool stamped = false;
    std::uint64_t received = 0;
  };
  // One per camera: its own thread, detector and one-frame slot, so that one camera's images
  // (however slow to decode or detect) never delay another's.
  struct Lane {
    const perception::CameraConfig* camera = nullptr;
    std::unique_ptr<perception::MarkerPipeline> pipeline;  // its thread only
    mutable std::mutex mutex;
    std::condition_variable wake;
    std::optional<Pending> pending;
    std::uint64_t received = 0, processed = 0;
    double last_preview = -1e9;  // when a captured frame was last encoded for the preview [s]
    std::optional<CameraImage> image;
    bool stop = false;
    std::thread thread;
  };

  Lane* lane(const std::string& camera) const;
  std::string offer(Lane& lane, Pending p);
  void run(Lane& lane);

  const perception::PerceptionConfig& config_;
  ControlLoop& loop_;
  Metrics& metrics_;
  std::vector<std::unique_ptr<Lane>> lanes_;
};

}  // namespace capstack::server
