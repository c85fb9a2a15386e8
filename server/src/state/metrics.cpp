#include "state/metrics.hpp"

#include <algorithm>
#include <cstdarg>
#include <cstdio>

namespace capstack::server {
namespace {

constexpr std::array<double, 16> kTimeBounds{5e-6, 1e-5, 2e-5, 3e-5, 5e-5, 7.5e-5, 1e-4, 1.5e-4,
                                             2e-4, 3e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 5e-2};

__attribute__((format(printf, 2, 3))) void line(std::string& out, const char* fmt, ...) {
  char buf[512];
  va_list args;
  va_start(args, fmt);
  const int n = std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  if (n > 0) out.append(buf, static_cast<std::size_t>(std::min(n, static_cast<int>(sizeof buf) - 1)));
}

void counter(std::string& out, const char* name, const char* help, std::uint64_t v, const char* type = "counter") {
  line(out, "# HELP %s %s\n# TYPE %s %s\n%s %llu\n", name, help, name, type, name, static_cast<unsigned long long>(v));
}

}  // namespace

template <std::size_t N>
void Histogram<N>::render(std::string& out, const char* name, const char* help) const {
  line(out, "# HELP %s %s\n# TYPE %s histogram\n", name, help, name);
  std::uint64_t cumulative = 0;
  for (std::size_t i = 0; i < N; ++i) {
    cumulative += counts_[i].load(std::memory_order_relaxed);
    line(out, "%s_bucket{le=\"%g\"} %llu\n", name, bounds_[i], static_cast<unsigned long long>(cumulative));
  }
  cumulative += counts_[N].load(std::memory_order_relaxed);
  line(out, "%s_bucket{le=\"+Inf\"} %llu\n", name, static_cast<unsigned long long>(cumulative));
  line(out, "%s_sum %.9f\n%s_count %llu\n", name, static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) * 1e-9, name,
       static_cast<unsigned long long>(cumulative));
}

constexpr std::array<double, 36> kJitterBounds{
    1e-6,   2e-6,   5e-6,   1e-5,   2e-5,   3e-5,   4e-5,   5e-5,   6e-5,   7e-5,   8e-5,   9e-5,
    1e-4,   1.1e-4, 1.2e-4, 1.3e-4, 1.4e-4, 1.5e-4, 1.6e-4, 1.7e-4, 1.8e-4, 1.9e-4, 2e-4,   2.2e-4,
    2.5e-4, 3e-4,   3.5e-4, 4e-4,   5e-4,   7.5e-4, 1e-3,   2e-3,   5e-3,   1e-2,   2e-2,   5e-2};

constexpr std::array<double, 24> kStreamBounds{
    1e-5,   2e-5,   3e-5,   5e-5,   7.5e-5, 1e-4,   1.5e-4, 2e-4,   3e-4,   4e-4,   5e-4,   6e-4,
    7e-4,   8e-4,   9e-4,   1e-3,   1.2e-3, 1.5e-3, 2e-3,   3e-3,   5e-3,   1e-2,   2e-2,   5e-2};

constexpr std::array<double, 16> kDetectionBounds{1e-3, 2e-3, 3e-3, 5e-3, 7.5e-3, 1e-2, 1.5e-2, 2e-2,
                                                  3e-2, 5e-2, 7.5e-2, 0.1, 0.15, 0.25, 0.5, 1.0};

Metrics::Metrics()
    : tick_seconds(kTimeBounds), solve_seconds(kTimeBounds), publish_seconds(kTimeBounds), jitter_seconds(kJitterBounds),
      runqueue_wait_seconds(kJitterBounds), spin_gap_seconds(kJitterBounds),
      stream_wake_seconds(kStreamBounds), stream_dispatch_seconds(kStreamBounds), stream_written_seconds(kStreamBounds),
      detection_seconds(kDetectionBounds) {}

std::string Metrics::render() const {
  std::string out;
  out.reserve(8192);
  line(out, "# HELP capstack_tick_rate_hz Configured control rate.\n# TYPE capstack_tick_rate_hz gauge\ncapstack_tick_rate_hz %g\n",
       configured_rate);
  line(out,
       "# HELP capstack_tick_rate_measured_hz Ticks in the last second.\n# TYPE capstack_tick_rate_measured_hz gauge\n"
       "capstack_tick_rate_measured_hz %.3f\n",
       static_cast<double>(measured_rate_mhz.load(std::memory_order_relaxed)) * 1e-3);
  counter(out, "capstack_ticks_total", "Control ticks run.", ticks.load(std::memory_order_relaxed));
  counter(out, "capstack_held_ticks_total", "Ticks with joint velocities forced to zero.", held_ticks.load(std::memory_order_relaxed));
  counter(out, "capstack_chatter_ticks_total", "Ticks in which a joint's commanded velocity reversed above 0.5 rad/s on both sides (goal 0).",
          chatter_ticks.load(std::memory_order_relaxed));
  counter(out, "capstack_overruns_total", "Ticks that ended after the next tick's deadline.", overruns.load(std::memory_order_relaxed));
  tick_seconds.render(out, "capstack_tick_seconds", "Controller tick duration.");
  solve_seconds.render(out, "capstack_solve_seconds", "Hierarchical QP solve duration.");
  jitter_seconds.render(out, "capstack_loop_jitter_seconds", "How late the control loop woke up for a tick.");
  runqueue_wait_seconds.render(out, "capstack_loop_runqueue_wait_seconds",
                               "Per tick, how long the control thread waited on a run queue from going to sleep to the end of the tick.");
  spin_gap_seconds.render(out, "capstack_loop_spin_gap_seconds",
                          "Per tick, the longest time the control thread did not run while spinning before its deadline.");
  publish_seconds.render(out, "capstack_publish_seconds", "Serialising one state frame.");
  stream_wake_seconds.render(out, "capstack_stream_wake_seconds", "From a state frame's tick to the publisher thread awake.");
  stream_dispatch_seconds.render(out, "capstack_stream_dispatch_seconds",
                                 "From a state frame's tick to a client's connection taking it (per client).");
  stream_written_seconds.render(out, "capstack_stream_written_seconds",
                                "From a state frame's tick to its write to a client completed (per client).");
  line(out, "# HELP capstack_clients Connected WebSocket clients.\n# TYPE capstack_clients gauge\ncapstack_clients %lld\n",
       static_cast<long long>(clients.load(std::memory_order_relaxed)));
  counter(out, "capstack_clients_total", "WebSocket clients accepted.", clients_total.load(std::memory_order_relaxed));
  counter(out, "capstack_clients_closed_slow_total", "Clients closed because their message queue overflowed.",
          clients_closed_slow.load(std::memory_order_relaxed));
  counter(out, "capstack_state_frames_published_total", "State frames serialised.", frames_published.load(std::memory_order_relaxed));
  counter(out, "capstack_state_frames_sent_total", "State frames written to clients.", frames_sent.load(std::memory_order_relaxed));
  counter(out, "capstack_state_frames_dropped_total", "State frames replaced by a newer one before a client could take them.",
          frames_dropped.load(std::memory_order_relaxed));
  counter(out, "capstack_messages_sent_total", "Acks, errors and events written to clients.", messages_sent.load(std::memory_order_relaxed));
  counter(out, "capstack_commands_accepted_total", "Commands acknowledged.", commands_accepted.load(std::memory_order_relaxed));
  counter(out, "capstack_commands_rejected_total", "Commands answered with an error.", commands_rejected.load(std::memory_order_relaxed));
  line(out,
       "# HELP capstack_foxglove_sessions Connected Foxglove WebSocket clients.\n# TYPE capstack_foxglove_sessions gauge\n"
       "capstack_foxglove_sessions %lld\n",
       static_cast<long long>(foxglove_sessions.load(std::memory_order_relaxed)));
  counter(out, "capstack_foxglove_sessions_total", "Foxglove WebSocket clients accepted.", foxglove_sessions_total.load(std::memory_order_relaxed));
  counter(out, "capstack_foxglove_messages_sent_total", "Channel messages written to Foxglove clients.",
          foxglove_messages_sent.load(std::memory_order_relaxed));
  counter(out, "capstack_foxglove_messages_dropped_total", "Channel messages replaced by a newer one before a Foxglove client could take them.",
          foxglove_messages_dropped.load(std::memory_order_relaxed));
  counter(out, "capstack_foxglove_client_messages_total", "Messages Foxglove clients published on client channels.",
          foxglove_client_messages.load(std::memory_order_relaxed));
  counter(out, "capstack_camera_frames_received_total", "Camera frames accepted for detection.",
          camera_frames_received.load(std::memory_order_relaxed));
  counter(out, "capstack_camera_frames_processed_total", "Camera frames run through detection.",
          camera_frames_processed.load(std::memory_order_relaxed));
  counter(out, "capstack_camera_frames_dropped_total", "Camera frames replaced by a newer one before detection.",
          camera_frames_dropped.load(std::memory_order_relaxed));
  counter(out, "capstack_camera_frames_rejected_total", "Camera frames refused (not an image, unknown camera, wrong size).",
          camera_frames_rejected.load(std::memory_order_relaxed));
  counter(out, "capstack_tags_detected_total", "AprilTags detected in camera frames.", tags_detected.load(std::memory_order_relaxed));
  detection_seconds.render(out, "capstack_detection_seconds", "Decoding, tag detection and pose estimation of one camera frame.");
  return out;
}

template class Histogram<16>;
template class Histogram<36>;
template class Histogram<24>;

}  // namespace capstack::server
