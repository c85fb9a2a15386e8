#pragma once
// The hub between the control loop and the WebSocket sessions (native or Foxglove): the session
// registry and the publisher thread, which serialises each due state frame once and hands the
// same shared strings to every session that wants them, and routes acks and events from the
// loop's outbox.

#include "config/options.hpp"
#include "loop/control_loop.hpp"
#include "state/metrics.hpp"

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
  void startPublisher(int cpu = -1);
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

 private:
  void publish();
  void sessions(std::vector<std::shared_ptr<Session>>& out) const;

  ControlLoop& loop_;
  Metrics& metrics_;
  const ServerOptions& options_;
  mutable std::mutex mutex_;
  std::map<std::uint64_t, std::weak_ptr<Session>> sessions_;
  std::uint64_t next_id_ = 1;
  mutable std::mutex state_mutex_;
  SharedText latest_state_;
  std::unique_ptr<foxglove::Encoder> foxglove_;  // publisher thread only
  std::thread publisher_;
  std::atomic<bool> stop_{false}, shutting_down_{false};
  MarkerWorker* markers_ = nullptr;
  std::shared_ptr<DriverLink> driver_;
};

}  // namespace capstack::server
