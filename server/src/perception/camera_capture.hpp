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

  // False when the source cannot be opened: the message goes to stderr and to the camera's state
  // (error, camera_error event); the server runs on without it.
  bool start();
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
