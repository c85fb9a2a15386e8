#pragma once
// --record FILE: accepted input-stream commands (skeleton frames, targets, objects) and camera
// images as a JSON-lines recording (docs/clients.md, "Recordings"), which clients/replay.py plays
// back. Callers only append to a queue under a short lock; a writer thread formats and writes.

#include <condition_variable>
#include <cstdint>
#include <fstream>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace capstack::server {

class Recorder {
 public:
  // Creates (truncates) `path` and writes the header line. Throws std::runtime_error when the
  // file cannot be written.
  Recorder(const std::string& path, const std::string& description);
  ~Recorder();  // writes what is queued, then closes
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // A client message as received (its "id" is dropped), `received` its arrival [Unix s].
  void record(double received, std::shared_ptr<const std::string> text);
  // A camera image: written to <FILE>.images/<n>.<ext> and recorded as an image record.
  void recordImage(double received, std::string camera, std::shared_ptr<const std::string> bytes, std::string ext);

  std::uint64_t written() const;  // records written so far
  std::uint64_t failed() const;   // records that could not be written (bad JSON cannot happen: they were accepted)

 private:
  struct Item {
    double received = 0.0;
    std::shared_ptr<const std::string> text;  // message JSON or image bytes
    std::string camera, ext;                  // images only
  };
  void run();
  void write(const Item& item);

  std::string path_, image_dir_;
  std::ofstream out_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::vector<Item> queue_, writing_;
  bool stop_ = false;
  double t0_ = -1.0, last_t_ = 0.0;
  std::uint64_t images_ = 0, written_ = 0, failed_ = 0;
  std::thread thread_;
};

}  // namespace capstack::server
