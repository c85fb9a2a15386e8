#include "robot/driver_robot.hpp"

#include "robot/driver_protocol.hpp"
#include "state/unix_time.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace capstack::server {
namespace {

DriverMeasurement emptyMeasurement(int nq) {
  DriverMeasurement m;
  m.q = Eigen::VectorXd::Zero(nq);
  m.qdot = Eigen::VectorXd::Zero(nq);
  m.effort = Eigen::VectorXd::Zero(nq);
  return m;
}

DriverCommand emptyCommand(int nq) {
  DriverCommand c;
  c.q = Eigen::VectorXd::Zero(nq);
  c.qdot = Eigen::VectorXd::Zero(nq);
  return c;
}

}  // namespace

DriverLink::DriverLink(const model::RobotModel& model, DriverConfig config, double control_rate)
    : model_(model), config_(std::move(config)), control_rate_(control_rate), measurements_(emptyMeasurement(model.nq)),
      commands_(emptyCommand(model.nq)) {
  if (!(config_.stale_timeout > 0.0)) throw std::invalid_argument("driver backend: the measurement timeout must be > 0");
  doorbell_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (doorbell_ < 0) throw std::runtime_error(std::string("driver backend: eventfd: ") + std::strerror(errno));
  events_.reserve(64);
}

DriverLink::~DriverLink() {
  if (doorbell_ >= 0) ::close(doorbell_);
}

bool DriverLink::claim(std::uint64_t session, std::uint64_t& holder) {
  std::uint64_t expected = 0;
  if (!holder_.compare_exchange_strong(expected, session, std::memory_order_acq_rel)) {
    holder = expected;
    return false;
  }
  state_.store(static_cast<int>(State::Connected), std::memory_order_release);
  return true;
}

void DriverLink::release(std::uint64_t session) {
  std::uint64_t expected = session;
  if (holder_.compare_exchange_strong(expected, 0, std::memory_order_acq_rel))
    state_.store(static_cast<int>(State::Disconnected), std::memory_order_release);
}

void DriverLink::post(nlohmann::json event) {
  std::lock_guard lock(events_mutex_);
  if (events_.size() < 256) events_.push_back(std::move(event));  // a flood of events is cut, not queued
}

void DriverLink::publishCommand(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot, double stamp) {
  DriverCommand& c = commands_.back();
  c.sequence = ++command_sequence_;
  c.stamp = stamp;
  c.q = q;
  c.qdot = qdot;
  commands_.publish();
  if (holder_.load(std::memory_order_acquire) == 0) return;
  const std::uint64_t one = 1;
  // Non-blocking; the counter only saturates after 2^64 - 2 unread rings.
  [[maybe_unused]] const auto written = ::write(doorbell_, &one, sizeof one);
}

void DriverLink::takeEvents(std::vector<nlohmann::json>& into) {
  std::unique_lock lock(events_mutex_, std::try_to_lock);
  if (!lock.owns_lock() || events_.empty()) return;
  into.swap(events_);
}

DriverRobot::DriverRobot(std::shared_ptr<DriverLink> link) : link_(std::move(link)), qdot_(Eigen::VectorXd::Zero(link_->model().nq)) {}

bool DriverRobot::read(Eigen::VectorXd& q) {
  const bool not_finite = link_->takeNotFinite();
  if (not_finite) finite_ = false;
  auto& slot = link_->measurements();
  if (!slot.take()) return false;
  const DriverMeasurement& m = slot.front();
  q = m.q;
  has_qdot_ = m.has_qdot;
  if (m.has_qdot) qdot_ = m.qdot;
  finite_ = m.finite && !not_finite;
  status_ = m.status;
  return true;
}

void DriverRobot::write(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) { link_->publishCommand(q, qdot, unixNow()); }

const char* DriverRobot::measurementFault() const {
  switch (link_->state()) {
    case DriverLink::State::NeverConnected: return "driver_not_connected";
    case DriverLink::State::Disconnected: return "driver_disconnected";
    case DriverLink::State::Connected: break;
  }
  if (!finite_) return "measurement_not_finite";
  if (status_ & driver::kStatusEStop) return "driver_estop";
  if (status_ & driver::kStatusFault) return "driver_fault";
  return nullptr;
}

}  // namespace capstack::server
