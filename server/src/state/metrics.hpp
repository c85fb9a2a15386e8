#pragma once
// Counters and histograms shared by the loop, the publisher and the sessions: relaxed atomics,
// written without locks or allocation, rendered as Prometheus text on request.

#include <array>
#include <atomic>
#include <cstdint>
#include <string>

namespace capstack::server {

template <std::size_t N>
class Histogram {
 public:
  explicit Histogram(const std::array<double, N>& bounds) : bounds_(bounds) {}
  void observe(double v) {
    std::size_t i = 0;
    while (i < N && v > bounds_[i]) ++i;
    counts_[i].fetch_add(1, std::memory_order_relaxed);
    // Sum in nanoseconds as an integer: atomic double addition is not lock-free everywhere.
    sum_ns_.fetch_add(static_cast<std::uint64_t>(v > 0 ? v * 1e9 : 0.0), std::memory_order_relaxed);
  }
  void render(std::string& out, const char* name, const char* help) const;

 private:
  std::array<double, N> bounds_;
  std::array<std::atomic<std::uint64_t>, N + 1> counts_{};
  std::atomic<std::uint64_t> sum_ns_{0};
};

using TimeHistogram = Histogram<16>;
// The loop's wake-up lateness: 10–20 µs steps around the 200 µs jitter goal, so that a p99 near
// it is read within a few per cent rather than interpolated across a 200–300–500 µs bucket.
using JitterHistogram = Histogram<36>;
// A state frame's way out, measured from its tick's stamp: 10–100 µs steps up to the 2 ms goal.
using StreamHistogram = Histogram<24>;

struct Metrics {
  Metrics();
  TimeHistogram tick_seconds, solve_seconds, publish_seconds;
  JitterHistogram jitter_seconds;
  // Per tick, how long the loop waited on a run queue from going to sleep to the end of the tick
  // (same buckets as the jitter): lateness beyond it was not another thread's doing.
  JitterHistogram runqueue_wait_seconds;
  // Per tick, the longest step of the clock while the loop spun before its deadline (--spin-us):
  // time the thread did not run although it never gave up its CPU.
  JitterHistogram spin_gap_seconds;
  // Each state frame from its tick's stamp (the end of the tick) to: the publisher thread awake
  // (once per frame), a session's strand running its hand-over (per session), the session's
  // write of it completed (per session; the kernel has the bytes).
  StreamHistogram stream_wake_seconds, stream_dispatch_seconds, stream_written_seconds;
  std::atomic<std::uint64_t> ticks{0}, overruns{0}, held_ticks{0}, chatter_ticks{0};
  std::atomic<std::uint64_t> commands_accepted{0}, commands_rejected{0};
  std::atomic<std::uint64_t> frames_published{0}, frames_sent{0}, frames_dropped{0};
  std::atomic<std::uint64_t> messages_sent{0}, clients_total{0}, clients_closed_slow{0};
  std::atomic<std::int64_t> clients{0};
  // Foxglove WebSocket sessions (also counted in clients): messages are per channel message.
  std::atomic<std::int64_t> foxglove_sessions{0};
  std::atomic<std::uint64_t> foxglove_sessions_total{0}, foxglove_messages_sent{0}, foxglove_messages_dropped{0};
  std::atomic<std::uint64_t> foxglove_client_messages{0};
  std::atomic<std::uint64_t> measured_rate_mhz{0};  // ticks per second over the last second, ×1000
  // Camera frames (docs/markers.md): received = accepted into a camera's slot; dropped = replaced
  // by a newer frame before detection (or refused by a full control queue); rejected = not an
  // image, unknown camera, undecodable or of the wrong size.
  std::atomic<std::uint64_t> camera_frames_received{0}, camera_frames_processed{0}, camera_frames_dropped{0};
  std::atomic<std::uint64_t> camera_frames_rejected{0}, tags_detected{0};
  TimeHistogram detection_seconds;  // decode + detection + pose per frame
  double configured_rate = 0.0;

  std::string render() const;
};

}  // namespace capstack::server
