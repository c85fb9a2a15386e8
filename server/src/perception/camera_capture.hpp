#pragma once
// --camera: frames from a V4L2 device (a number or /dev/videoN) or a video file, opened with
// OpenCV, fed to the marker worker as one of the scenario's cameras. A file plays at its frame
// rate, once. Runs on its own thread.

#include <atomic>
#include <memory>
#include <string>
#include <thread>

namespace capstack::server {

class MarkerWorker;

class CameraCapture {
 public:
  CameraCapture(std::string source, std::string camera, MarkerWorker& worker);
  ~CameraCapture();
  CameraCapture(const CameraCapture&) = delete;
  CameraCapture& operator=(const CameraCapture&) = delete;

  // Throws std::runtime_error when the source cannot be opened.
  void start();
  void stop();

 private:
  void run();

  std::string source_, camera_;
  MarkerWorker& worker_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace capstack::server
