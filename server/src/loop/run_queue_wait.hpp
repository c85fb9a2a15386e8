#pragma once
// How long the calling thread waited on a run queue (runnable, not running) between a mark and
// now, from the scheduler's own account (/proc/thread-self/schedstat, CONFIG_SCHED_INFO). The
// control loop marks before it sleeps and reads at the end of the next tick: a tick that woke late
// without waiting on a run queue was not held back by another thread of this machine — its timer
// fired late or its CPU was not running (in a VM: the host ran something else).

#include <fcntl.h>
#include <unistd.h>

#include <charconv>
#include <cstdint>

namespace capstack::server {

class RunQueueWait {
 public:
  // Opens the calling thread's schedstat; without it, sinceMark() returns a negative value.
  RunQueueWait() : fd_(::open("/proc/thread-self/schedstat", O_RDONLY | O_CLOEXEC)) {}
  ~RunQueueWait() {
    if (fd_ >= 0) ::close(fd_);
  }
  RunQueueWait(const RunQueueWait&) = delete;
  RunQueueWait& operator=(const RunQueueWait&) = delete;

  // One pread each, no allocation.
  void mark() { mark_ns_ = read(); }
  // Seconds spent waiting on a run queue since mark(); < 0 when the kernel does not report it.
  double sinceMark() const {
    const std::int64_t now = read();
    if (now < 0 || mark_ns_ < 0) return -1.0;
    return static_cast<double>(now - mark_ns_) * 1e-9;
  }

 private:
  // The file is "<run ns> <wait ns> <timeslices>".
  std::int64_t read() const {
    if (fd_ < 0) return -1;
    char buf[96];
    const ssize_t n = ::pread(fd_, buf, sizeof buf, 0);
    if (n <= 0) return -1;
    const char* end = buf + n;
    const char* p = buf;
    while (p < end && *p != ' ') ++p;  // skip the run time
    std::int64_t wait = -1;
    if (p < end && std::from_chars(p + 1, end, wait).ec != std::errc{}) return -1;
    return wait;
  }

  int fd_;
  std::int64_t mark_ns_ = -1;
};

}  // namespace capstack::server
