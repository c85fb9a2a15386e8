#include "record/recorder.hpp"

#include <nlohmann/json.hpp>

#include <pthread.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace capstack::server {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

std::string fixed(double v, int digits) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace

Recorder::Recorder(const std::string& path, const std::string& description)
    : path_(path), image_dir_(path + ".images"), out_(path, std::ios::out | std::ios::trunc) {
  if (!out_) throw std::runtime_error("--record: cannot write '" + path + "'");
  const double now = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  out_ << json{{"recording", "capstack"}, {"version", 1}, {"created", now}, {"description", description}}.dump() << '\n';
  out_.flush();
  if (!out_) throw std::runtime_error("--record: cannot write '" + path + "'");
  queue_.reserve(256);
  writing_.reserve(256);
  thread_ = std::thread([this] {
    pthread_setname_np(pthread_self(), "capstack-record");
    run();
  });
}

Recorder::~Recorder() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_one();
  if (thread_.joinable()) thread_.join();
}

void Recorder::record(double received, std::shared_ptr<const std::string> text) {
  {
    std::lock_guard lock(mutex_);
    queue_.push_back({received, std::move(text), {}, {}});
  }
  wake_.notify_one();
}

void Recorder::recordImage(double received, std::string camera, std::shared_ptr<const std::string> bytes, std::string ext) {
  {
    std::lock_guard lock(mutex_);
    queue_.push_back({received, std::move(bytes), std::move(camera), std::move(ext)});
  }
  wake_.notify_one();
}

std::uint64_t Recorder::written() const {
  std::lock_guard lock(mutex_);
  return written_;
}

std::uint64_t Recorder::failed() const {
  std::lock_guard lock(mutex_);
  return failed_;
}

void Recorder::run() {
  for (;;) {
    bool stopping = false;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      writing_.swap(queue_);
      stopping = stop_;
    }
    std::uint64_t ok = 0, bad = 0;
    for (const Item& item : writing_) {
      try {
        write(item);
        ++ok;
      } catch (const std::exception& e) {
        ++bad;
        std::fprintf(stderr, "capstack-server: --record: %s\n", e.what());
      }
    }
    writing_.clear();
    out_.flush();
    {
      std::lock_guard lock(mutex_);
      written_ += ok;
      failed_ += bad;
    }
    if (stopping) {
      std::lock_guard lock(mutex_);
      if (queue_.empty()) return;
    }
  }
}

// Writer thread only.
void Recorder::write(const Item& item) {
  if (t0_ < 0.0) t0_ = item.received;
  // Items come from several threads (images from the network, commands from the control loop), so
  // arrival times can be a little out of queue order: t never goes back (the format is in time order).
  last_t_ = std::max(last_t_, item.received - t0_);
  const std::string t = fixed(last_t_, 6);
  if (!item.camera.empty()) {
    fs::create_directories(image_dir_);
    char name[32];
    std::snprintf(name, sizeof name, "%06llu.", static_cast<unsigned long long>(++images_));
    const fs::path file = fs::path(image_dir_) / (name + item.ext);
    std::ofstream img(file, std::ios::binary | std::ios::trunc);
    img.write(item.text->data(), static_cast<std::streamsize>(item.text->size()));
    if (!img) throw std::runtime_error("cannot write '" + file.string() + "'");
    const std::string rel = fs::path(image_dir_).filename().string() + "/" + file.filename().string();
    out_ << "{\"t\":" << t << ",\"image\":" << json{{"camera", item.camera}, {"file", rel}}.dump() << "}\n";
  } else {
    json msg = json::parse(*item.text);
    msg.erase("id");
    out_ << "{\"t\":" << t << ",\"msg\":" << msg.dump(-1, ' ', false, json::error_handler_t::replace) << "}\n";
  }
  if (!out_) throw std::runtime_error("cannot write '" + path_ + "'");
}

}  // namespace capstack::server
