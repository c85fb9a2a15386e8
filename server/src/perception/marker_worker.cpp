#include "perception/marker_worker.hpp"

#include "loop/control_loop.hpp"
#include "record/recorder.hpp"
#include "state/unix_time.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <pthread.h>

#include <chrono>

namespace capstack::server {
namespace {

double steadyNow() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// The image formats we decode, by their signature.
const char* imageType(const std::string& b) {
  if (b.size() >= 8 && b.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0) return "image/png";
  if (b.size() >= 3 && static_cast<unsigned char>(b[0]) == 0xFF && static_cast<unsigned char>(b[1]) == 0xD8 &&
      static_cast<unsigned char>(b[2]) == 0xFF)
    return "image/jpeg";
  return nullptr;
}

}  // namespace

MarkerWorker::MarkerWorker(const perception::PerceptionConfig& config, ControlLoop& loop, Metrics& metrics)
    : config_(config), loop_(loop), metrics_(metrics), pipeline_(config) {
  for (const auto& c : config_.cameras) slots_[c.name];
}

MarkerWorker::~MarkerWorker() { stop(); }

void MarkerWorker::start() {
  {
    std::lock_guard lock(mutex_);
    stop_ = false;
  }
  thread_ = std::thread([this] {
    pthread_setname_np(pthread_self(), "capstack-marker");
    run();
  });
}

void MarkerWorker::stop() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

std::string MarkerWorker::offerEncoded(const std::string& camera, std::shared_ptr<const std::string> bytes,
                                       std::optional<double> stamp, std::string& message) {
  const char* type = bytes ? imageType(*bytes) : nullptr;
  if (!type) {
    metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
    message = "the image is neither PNG nor JPEG";
    return "invalid_image";
  }
  Pending p;
  p.bytes = bytes;
  p.stamped = stamp.has_value();
  p.stamp = stamp.value_or(unixNow());
  const double received = unixNow();
  std::string code = offer(camera, std::move(p), message);
  if (code.empty()) {
    // --record: every accepted image, as an image record with its file next to the recording.
    if (Recorder* r = loop_.options().recorder) r->recordImage(received, camera, bytes, type[6] == 'p' ? "png" : "jpg");
    std::lock_guard lock(mutex_);
    images_[camera] = {std::move(bytes), type, slots_[camera].received};
  }
  return code;
}

std::string MarkerWorker::offerImage(const std::string& camera, cv::Mat image, std::optional<double> stamp, std::string& message) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) {
    metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
    message = "expected an 8-bit grey or BGR image";
    return "invalid_image";
  }
  Pending p;
  p.image = std::move(image);
  p.stamped = stamp.has_value();
  p.stamp = stamp.value_or(unixNow());
  return offer(camera, std::move(p), message);
}

std::string MarkerWorker::offer(const std::string& camera, Pending p, std::string& message) {
  {
    std::lock_guard lock(mutex_);
    const auto it = slots_.find(camera);
    if (it == slots_.end()) {
      metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
      message = "no camera '" + camera + "' in the scenario's perception.cameras";
      return "unknown_camera";
    }
    metrics_.camera_frames_received.fetch_add(1, std::memory_order_relaxed);
    ++it->second.received;
    if (it->second.pending) metrics_.camera_frames_dropped.fetch_add(1, std::memory_order_relaxed);  // the newest wins
    it->second.pending = std::move(p);
  }
  wake_.notify_one();
  return {};
}

void MarkerWorker::reportError(const std::string& camera, std::string message) {
  auto frame = std::make_shared<MarkerFrame>();
  frame->camera = camera;
  frame->stamp = unixNow();
  frame->error = std::move(message);
  loop_.submitMarkers(std::move(frame));
}

std::optional<CameraImage> MarkerWorker::latestImage(const std::string& camera) const {
  std::lock_guard lock(mutex_);
  const auto it = images_.find(camera);
  if (it == images_.end()) return std::nullopt;
  return it->second;
}

void MarkerWorker::run() {
  perception::FrameResult result;
  cv::Mat grey;
  const std::size_t n = config_.cameras.size();
  for (;;) {
    std::string camera;
    Pending p;
    std::uint64_t seq = 0;
    {
      std::unique_lock lock(mutex_);
      // Round-robin over the cameras with a waiting frame, so that one busy camera cannot starve another.
      auto ready = [&] {
        for (std::size_t k = 0; k < n; ++k) {
          const std::size_t i = (next_camera_ + k) % n;
          if (slots_[config_.cameras[i].name].pending) {
            next_camera_ = i;
            return true;
          }
        }
        return false;
      };
      wake_.wait(lock, [&] { return stop_ || ready(); });
      if (stop_) return;
      camera = config_.cameras[next_camera_].name;
      next_camera_ = (next_camera_ + 1) % n;
      Slot& slot = slots_[camera];
      p = std::move(*slot.pending);
      slot.pending.reset();
      seq = ++slot.processed;
    }
    auto frame = std::make_shared<MarkerFrame>();
    frame->camera = camera;
    frame->seq = seq;
    frame->stamp = p.stamp;
    frame->stamped = p.stamped;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      if (p.bytes) {
        const cv::Mat raw(1, static_cast<int>(p.bytes->size()), CV_8UC1, const_cast<char*>(p.bytes->data()));
        grey = cv::imdecode(raw, cv::IMREAD_GRAYSCALE);
        if (grey.empty()) throw std::invalid_argument("the image could not be decoded");
      } else if (p.image.channels() == 3) {
        cv::cvtColor(p.image, grey, cv::COLOR_BGR2GRAY);
      } else {
        grey = p.image;
      }
      frame->width = grey.cols;
      frame->height = grey.rows;
      pipeline_.process(camera, grey, steadyNow(), result);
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
      if (!p.bytes) {
        // A local capture source: keep a JPEG of it for the dashboard, a few times per second.
        const double now = steadyNow();
        bool due = false;
        {
          std::lock_guard lock(mutex_);
          Slot& slot = slots_[camera];
          due = now - slot.last_preview > 0.2;
          if (due) slot.last_preview = now;
        }
        if (due) {
          std::vector<unsigned char> jpeg;
          cv::imencode(".jpg", grey, jpeg, {cv::IMWRITE_JPEG_QUALITY, 80});
          auto bytes = std::make_shared<const std::string>(jpeg.begin(), jpeg.end());
          std::lock_guard lock(mutex_);
          images_[camera] = {std::move(bytes), "image/jpeg", seq};
        }
      }
    } catch (const std::exception& e) {  // cv::Exception is a std::exception
      metrics_.camera_frames_rejected.fetch_add(1, std::memory_order_relaxed);
      frame->error = e.what();
      frame->tags.clear();
    }
    frame->detect_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    metrics_.detection_seconds.observe(frame->detect_seconds);
    if (!loop_.submitMarkers(std::move(frame))) metrics_.camera_frames_dropped.fetch_add(1, std::memory_order_relaxed);
  }
}

}  // namespace capstack::server
