#pragma once
// The `driver` backend (docs/driver.md): an external process — a vendor SDK loop, a ROS 2 bridge,
// a fieldbus master — connects over the WebSocket subprotocol capstack.driver.v1 and moves the
// robot. DriverLink is what the control thread and the driver's network session share:
//   - a newest-wins slot of commands (control thread → session) and one of measurements (session
//     → control thread), both preallocated and lock-free (LatestSlot);
//   - a doorbell (an eventfd) the control thread rings after each command: a non-blocking
//     write(2) that wakes the session's io thread, which sends the newest command;
//   - the claim that lets one driver in at a time, and the connection state;
//   - events for the operators (driver connected, refused, frames rejected), queued by the
//     network side and taken by the control thread with try_lock (it never waits for them).
// DriverRobot is the Robot the control loop sees.

#include "loop/robot.hpp"
#include "robot/latest_slot.hpp"

#include "capstack/model/robot_model.hpp"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace capstack::server {

struct DriverConfig {
  std::string token;           // robot.driver.token / --driver-token; empty: any driver (a warning at startup)
  double stale_timeout = 0.05;  // robot.measurement_timeout / --measurement-timeout [s]
};

struct DriverCommand {
  std::uint64_t sequence = 0;
  double stamp = 0.0;  // [Unix s] when the control thread wrote it
  Eigen::VectorXd q, qdot;  // model order
};

struct DriverMeasurement {
  std::uint64_t sequence = 0, command_sequence = 0;
  double stamp = 0.0;     // the driver's clock [s]
  double received = 0.0;  // [Unix s]
  std::uint32_t status = 0;
  bool has_qdot = false, has_effort = false;
  bool finite = true;  // every number of the frame finite (q may hold the non-finite value)
  Eigen::VectorXd q, qdot, effort;  // model order
};

class DriverLink {
 public:
  enum class State : int { NeverConnected, Connected, Disconnected };

  DriverLink(const model::RobotModel& model, DriverConfig config, double control_rate);
  ~DriverLink();
  DriverLink(const DriverLink&) = delete;
  DriverLink& operator=(const DriverLink&) = delete;

  const model::RobotModel& model() const { return model_; }
  const DriverConfig& config() const { return config_; }
  double controlRate() const { return control_rate_; }

  // Network side. claim: true when `session` now drives (false: `holder` holds the link).
  bool claim(std::uint64_t session, std::uint64_t& holder);
  void release(std::uint64_t session);
  std::uint64_t holder() const { return holder_.load(std::memory_order_acquire); }
  LatestSlot<DriverMeasurement>& measurements() { return measurements_; }
  LatestSlot<DriverCommand>& commands() { return commands_; }
  int doorbell() const { return doorbell_; }  // readable when a command was published
  // A measurement with a non-finite number was published: remembered until the control thread
  // takes it, so that a newer measurement in the slot cannot hide it.
  void markNotFinite() { not_finite_.store(true, std::memory_order_release); }
  bool takeNotFinite() { return not_finite_.exchange(false, std::memory_order_acq_rel); }
  void post(nlohmann::json event);

  // Control thread.
  State state() const { return static_cast<State>(state_.load(std::memory_order_acquire)); }
  void publishCommand(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot, double stamp);
  void takeEvents(std::vector<nlohmann::json>& into);

 private:
  const model::RobotModel& model_;
  DriverConfig config_;
  double control_rate_;
  std::atomic<std::uint64_t> holder_{0};
  std::atomic<int> state_{static_cast<int>(State::NeverConnected)};
  std::atomic<bool> not_finite_{false};
  LatestSlot<DriverMeasurement> measurements_;
  LatestSlot<DriverCommand> commands_;
  std::uint64_t command_sequence_ = 0;
  int doorbell_ = -1;
  std::mutex events_mutex_;
  std::vector<nlohmann::json> events_;
};

class DriverRobot final : public Robot {
 public:
  explicit DriverRobot(std::shared_ptr<DriverLink> link);
  std::string name() const override { return "external driver (capstack.driver.v1)"; }
  bool simulated() const override { return false; }
  bool measures() const override { return true; }
  bool read(Eigen::VectorXd& q) override;
  void write(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) override;
  const Eigen::VectorXd* measuredVelocity() const override { return has_qdot_ ? &qdot_ : nullptr; }
  const char* measurementFault() const override;
  void takeEvents(std::vector<nlohmann::json>& into) override { link_->takeEvents(into); }

  const std::shared_ptr<DriverLink>& link() const { return link_; }

 private:
  std::shared_ptr<DriverLink> link_;
  Eigen::VectorXd qdot_;
  bool has_qdot_ = false, finite_ = true;
  std::uint32_t status_ = 0;
};

}  // namespace capstack::server
