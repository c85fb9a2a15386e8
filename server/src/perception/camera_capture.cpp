#include "perception/camera_capture.hpp"

#include "perception/marker_worker.hpp"

#include <opencv2/videoio.hpp>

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

void CameraCapture::start() {
  impl_ = std::make_unique<Impl>();
  bool numeric = !source_.empty();
  for (const char ch : source_) numeric = numeric && ch >= '0' && ch <= '9';
  if (numeric) impl_->capture.open(std::stoi(source_), cv::CAP_ANY);
  else impl_->capture.open(source_, cv::CAP_ANY);
  if (!impl_->capture.isOpened()) throw std::runtime_error("--camera: cannot open '" + source_ + "'");
  impl_->is_file = !numeric && source_.rfind("/dev/", 0) != 0;
  stop_ = false;
  thread_ = std::thread([this] { run(); });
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
    if (!impl_->capture.read(frame) || frame.empty()) {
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
