#include "perception/camera_capture.hpp"

#include "perception/marker_worker.hpp"

#include <opencv2/videoio.hpp>

#include <pthread.h>

#include <chrono>
#include <cstdio>
#include <stdexcept>

namespace capstack::server {

struct CameraCapture::Impl {
  cv::VideoCapture capture;
  bool is_file = false;
};

CameraCapture::CameraCapture(std::string source, std::string camera, MarkerWorker& worker)
    : source_(std::move(source)), camera_(std::move(camera)), worker_(worker) {}

CameraCapture::~CameraCapture() {
  stop();
}

bool CameraCapture::start() {
  impl_ = std::make_unique<Impl>();
  bool numeric = !source_.empty() && source_.size() < 6;
  for (const char ch : source_) numeric = numeric && ch >= '0' && ch <= '9';
  // One named backend per kind of source instead of CAP_ANY: CAP_ANY probes every backend in turn
  // (GStreamer, FireWire through libusb, ...), which is slow, noisy and leaks in those libraries.
  // Devices through V4L2; files through FFmpeg, else OpenCV's own Motion-JPEG reader.
  const bool device = numeric || source_.rfind("/dev/", 0) == 0;
  try {
    if (numeric) impl_->capture.open(std::stoi(source_), cv::CAP_V4L2);
    else if (device) impl_->capture.open(source_, cv::CAP_V4L2);
    else if (!impl_->capture.open(source_, cv::CAP_FFMPEG)) impl_->capture.open(source_, cv::CAP_OPENCV_MJPEG);
  } catch (const std::exception& e) {  // some backends throw instead of failing
    std::fprintf(stderr, "capstack-server: --camera '%s': %s\n", source_.c_str(), e.what());
  }
  if (!impl_->capture.isOpened()) {
    const std::string message = "--camera: cannot open '" + source_ + "' (no such device or file, or not a video OpenCV can read)";
    std::fprintf(stderr, "capstack-server: %s; running without it\n", message.c_str());
    worker_.reportError(camera_, "capture_error", message);
    return false;
  }
  impl_->is_file = !device;
  stop_ = false;
  thread_ = std::thread([this] {
    pthread_setname_np(pthread_self(), "capstack-camera");
    run();
  });
  return true;
}

void CameraCapture::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void CameraCapture::run() {
  double fps = impl_->capture.get(cv::CAP_PROP_FPS);
  if (!(fps > 0.0 && fps < 1000.0)) fps = 30.0;
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(1.0 / fps));
  auto next = std::chrono::steady_clock::now();
  cv::Mat frame;
  std::uint64_t frames = 0;
  while (!stop_.load()) {
    bool ok = false;
    try {
      ok = impl_->capture.read(frame) && !frame.empty();
    } catch (const std::exception& e) {
      worker_.reportError(camera_, "capture_error", "--camera '" + source_ + "': " + e.what());
    }
    if (!ok) {
      std::printf("capstack-server: --camera '%s': end of stream after %llu frames\n", source_.c_str(),
                  static_cast<unsigned long long>(frames));
      return;
    }
    ++frames;
    const double stamp = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    std::string message;
    const std::string code = worker_.offerImage(camera_, frame.clone(), stamp, message);
    if (!code.empty() && frames == 1) std::printf("capstack-server: --camera '%s': %s\n", source_.c_str(), message.c_str());
    if (impl_->is_file) {
      // A file plays at its own rate; a device delivers at its rate by itself.
      next += period;
      std::this_thread::sleep_until(next);
    }
  }
}

}  // namespace capstack::server
