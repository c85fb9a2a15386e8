#pragma once
// The hub between the control loop and the WebSocket sessions (native or Foxglove): the session
// registry and the publisher thread, which serialises each due state frame once, and routes acks
// and events from the loop's outbox. The fan-out of a frame runs on the io threads, not on the
// publisher: it posts one job per fan-out lane (one lane per io thread), each lane hands the
// frame to its share of the sessions (docs/server.md, "Fan-out"), so the publisher's work per
// frame does not grow with the number of viewers.

#include "config/options.hpp"
#include "loop/control_loop.hpp"
#include "state/metrics.hpp"

#include <boost/asio/io_context.hpp>
#include <boost/asio/strand.hpp>

#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace capstack::foxglove {
class Encoder;
}

namespace capstack::server {

class Session;
class MarkerWorker;
struct StreamFrame;
class DriverLink;

class Hub {
 public:
  Hub(ControlLoop& loop, Metrics& metrics, const ServerOptions& options);
  ~Hub();

  std::uint64_t add(const std::shared_ptr<Session>& session);
  void remove(std::uint64_t id);
  std::size_t sessionCount() const;

  // cpu >= 0: the publisher thread runs there (the control loop's CPU: the loop wakes it there
  // cheaply right before it sleeps itself; a wake-up on another, idle CPU costs far more in a VM).
  // The frames' fan-out runs on io's threads (options().io_threads of them).
  void startPublisher(boost::asio::io_context& io, int cpu = -1);
  void stopPublisher();
  // Send a shutdown event and close every session (close code 1001).
  void closeAll();
  bool shuttingDown() const { return shutting_down_.load(); }

  SharedText latestState() const;
  ControlLoop& loop() { return loop_; }
  Metrics& metrics() { return metrics_; }
  const ServerOptions& options() const { return options_; }
  // Camera images go here; null when the scenario has no perception.
  void setMarkers(MarkerWorker* worker) { markers_ = worker; }
  MarkerWorker* markers() const { return markers_; }
  // The driver backend's link (docs/driver.md); null with another backend.
  void setDriver(std::shared_ptr<DriverLink> link) { driver_ = std::move(link); }
  const std::shared_ptr<DriverLink>& driver() const { return driver_; }

  // Foxglove sessions: which channels (bit t: Topic t) some session subscribes to, kept as a
  // count per channel so that the publisher encodes only those, without asking every session.
  void changeSubscriptions(std::uint32_t removed, std::uint32_t added);
  std::uint32_t subscribedTopics() const;

  // The sessions, in the order they connected: a copy replaced on every add and remove, so that
  // readers (the fan-out on the io threads) take it whole under the lock and walk it without.
  using Registry = std::vector<std::pair<std::uint64_t, std::weak_ptr<Session>>>;

 private:
  void publish();
  void fanOut(std::shared_ptr<const StreamFrame> frame);
  std::shared_ptr<const Registry> registry() const;
  void sessions(std::vector<std::shared_ptr<Session>>& out) const;

  ControlLoop& loop_;
  Metrics& metrics_;
  const ServerOptions& options_;
  mutable std::mutex mutex_;
  std::shared_ptr<const Registry> registry_;
  std::uint64_t next_id_ = 1;
  std::array<std::atomic<int>, 32> subscribers_{};  // per Foxglove topic bit
  // A lane is a strand: its jobs run one after the other, on whichever io thread is free, so a
  // session (always in lane id % lanes) is handed the frames in order.
  std::vector<boost::asio::strand<boost::asio::io_context::executor_type>> lanes_;
  std::uint64_t fanouts_ = 0;  // publisher thread: rotates where each fan-out starts
  mutable std::mutex state_mutex_;
  SharedText latest_state_;
  std::unique_ptr<foxglove::Encoder> foxglove_;  // publisher thread only
  std::thread publisher_;
  std::atomic<bool> stop_{false}, shutting_down_{false};
  MarkerWorker* markers_ = nullptr;
  std::shared_ptr<DriverLink> driver_;
};

}  // namespace capstack::server
