#include "perception/marker_worker.hpp"

#include "loop/control_loop.hpp"
#include "record/recorder.hpp"
#include "state/unix_time.hpp"

#include "capstack/perception/image_decoder.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <pthread.h>

#include <chrono>

namespace capstack::server {
namespace {

double steadyNow() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

}  // namespace

MarkerWorker::MarkerWorker(const perception::PerceptionConfig& config, ControlLoop& loop, Metrics& metrics)
    : config_(config), loop_(loop), metrics_(metrics) {
  for (const auto& c : config_.cameras) {
    auto l = std::make_unique<Lane>();
    l->camera = &c;
    l->pipeline = std::make_unique<perception::MarkerPipeline>(config_);
    lanes_.push_back(std::move(l));
  }
}

MarkerWorker::~MarkerWorker() { stop(); }

void MarkerWorker::start() {
  for (std::size_t i = 0; i < lanes_.size(); ++i) {
    Lane& l = *lanes_[i];
    {
      std::lock_guard lock(l.mutex);
      l.stop = false;
    }
    const std::string name = "capstack-mk" + std::to_string(i);
    l.thread = std::thread([this, &l, name] {
      pthread_setname_np(pthread_self(), name.substr(0, 15).c_str());
      run(l);
    });
  }
}

void MarkerWorker::stop() {
  for (auto& l : lanes_) {
    {
      std::lock_guard lock(l->mutex);
      l->stop = true;
    }
    l->wake.notify_all();
  }
  for (auto& l : lanes_)
    if (l->thread.joinable()) l->thread.join();
}

MarkerWorker::Lane* MarkerWorker::lane(const std::string& camera) const {
  for (const auto& l : lanes_)
    if (l->camera->name == camera) return l.get();
  return nullptr;
}

std::string MarkerWorker::offerEncoded(const std::string& camera, std::shared_ptr<const std::string> bytes,
                                       std::optional<double> stamp, std::string& message) {
  const char* type = bytes ? perception::imageContentType(*bytes) : nullptr;
  if (!type) {
    metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
    message = "the image is neither PNG nor JPEG";
    return "invalid_image";
  }
  Lane* l = lane(camera);
  if (!l) {
    metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
    message = "no camera '" + camera + "' in the scenario's perception.cameras";
    return "unknown_camera";
  }
  Pending p;
  try {
    // Microseconds (a PNG's CRCs: ~1 ms per MB): a bomb is refused by the size it declares.
    p.header = perception::parseImageHeader(*bytes);
    perception::checkImageSize(p.header, {l->camera->width, l->camera->height, config_.max_image_pixels});
  } catch (const perception::ImageError& e) {
    metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
    message = e.what();
    reportError(camera, e.code(), message);
    return e.code();
  }
  p.bytes = bytes;
  p.content_type = type;
  p.stamped = stamp.has_value();
  p.stamp = stamp.value_or(unixNow());
  const double received = unixNow();
  // --record: every accepted image, as an image record with its file next to the recording.
  if (Recorder* r = loop_.options().recorder) r->recordImage(received, camera, bytes, type[6] == 'p' ? "png" : "jpg");
  return offer(*l, std::move(p));
}

std::string MarkerWorker::offerImage(const std::string& camera, cv::Mat image, std::optional<double> stamp, std::string& message) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) {
    metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
    message = "expected an 8-bit grey or BGR image";
    return "invalid_image";
  }
  Lane* l = lane(camera);
  if (!l) {
    metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
    message = "no camera '" + camera + "' in the scenario's perception.cameras";
    return "unknown_camera";
  }
  Pending p;
  p.image = std::move(image);
  p.stamped = stamp.has_value();
  p.stamp = stamp.value_or(unixNow());
  return offer(*l, std::move(p));
}

std::string MarkerWorker::offer(Lane& l, Pending p) {
  {
    std::lock_guard lock(l.mutex);
    metrics_.camera_frames_received.fetch_add(1, std::memory_order_relaxed);
    p.received = ++l.received;
    if (l.pending) metrics_.camera_frames_dropped.fetch_add(1, std::memory_order_relaxed);  // the newest wins
    l.pending = std::move(p);
  }
  l.wake.notify_one();
  return {};
}

void MarkerWorker::reportError(const std::string& camera, std::string code, std::string message) {
  auto frame = std::make_shared<MarkerFrame>();
  frame->camera = camera;
  frame->stamp = unixNow();
  if (const Lane* l = lane(camera)) {
    std::lock_guard lock(l->mutex);
    frame->seq = l->processed;
  }
  frame->error_code = std::move(code);
  frame->error = std::move(message);
  loop_.submitMarkers(std::move(frame));
}

std::optional<CameraImage> MarkerWorker::latestImage(const std::string& camera) const {
  const Lane* l = lane(camera);
  if (!l) return std::nullopt;
  std::lock_guard lock(l->mutex);
  return l->image;
}

void MarkerWorker::run(Lane& l) {
  const perception::CameraConfig& camera = *l.camera;
  perception::FrameResult result;
  cv::Mat grey;
  for (;;) {
    Pending p;
    std::uint64_t seq = 0;
    {
      std::unique_lock lock(l.mutex);
      l.wake.wait(lock, [&] { return l.stop || l.pending.has_value(); });
      if (l.stop) return;
      p = std::move(*l.pending);
      l.pending.reset();
      seq = ++l.processed;
    }
    auto frame = std::make_shared<MarkerFrame>();
    frame->camera = camera.name;
    frame->seq = seq;
    frame->stamp = p.stamp;
    frame->stamped = p.stamped;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      if (p.bytes) {
        perception::decodeGrey(*p.bytes, p.header, grey);
      } else if (p.image.channels() == 3) {
        cv::cvtColor(p.image, grey, cv::COLOR_BGR2GRAY);
      } else {
        grey = p.image;
      }
      if (grey.cols != camera.width || grey.rows != camera.height)
        throw perception::ImageError("image_size_mismatch", "the image is " + std::to_string(grey.cols) + "x" +
                                                                std::to_string(grey.rows) + ", the camera is configured for " +
                                                                std::to_string(camera.width) + "x" + std::to_string(camera.height));
      frame->width = grey.cols;
      frame->height = grey.rows;
      l.pipeline->process(camera.name, grey, steadyNow(), result);
      for (const auto& t : result.tags) {
        MarkerTag m;
        m.id = t.detection.id;
        m.margin = t.detection.margin;
        m.corners = t.detection.corners;
        m.has_pose = t.has_pose;
        m.X_CT = t.pose.X_CT;
        m.error = t.pose.error;
        frame->tags.push_back(m);
      }
      metrics_.camera_frames_processed.fetch_add(1, std::memory_order_relaxed);
      metrics_.tags_detected.fetch_add(frame->tags.size(), std::memory_order_relaxed);
      if (p.bytes) {
        std::lock_guard lock(l.mutex);
        l.image = CameraImage{p.bytes, p.content_type, p.received};
      } else if (const double now = steadyNow(); now - l.last_preview > 0.2) {
        // A local capture source: keep a JPEG of it for the dashboard, a few times per second.
        l.last_preview = now;
        std::vector<unsigned char> jpeg;
        cv::imencode(".jpg", grey, jpeg, {cv::IMWRITE_JPEG_QUALITY, 80});
        auto bytes = std::make_shared<const std::string>(jpeg.begin(), jpeg.end());
        std::lock_guard lock(l.mutex);
        l.image = CameraImage{std::move(bytes), "image/jpeg", p.received};
      }
    } catch (const perception::ImageError& e) {
      metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
      frame->error_code = e.code();
      frame->error = e.what();
      frame->tags.clear();
    } catch (const cv::Exception& e) {  // OpenCV's own text is an assertion: name only what failed
      metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
      frame->error_code = "invalid_image";
      frame->error = "the image could not be processed (OpenCV: " + e.err + ")";
      frame->tags.clear();
    } catch (const std::exception& e) {
      metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
      frame->error_code = "invalid_image";
      frame->error = e.what();
      frame->tags.clear();
    }
    frame->detect_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    metrics_.detection_seconds.observe(frame->detect_seconds);
    if (!loop_.submitMarkers(std::move(frame))) metrics_.camera_frames_dropped.fetch_add(1, std::memory_order_relaxed);
  }
}

}  // namespace capstack::server
