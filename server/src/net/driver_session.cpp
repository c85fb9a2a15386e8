#include "net/driver_session.hpp"

#include "state/unix_time.hpp"

#include <boost/asio/post.hpp>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <set>

namespace capstack::server {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using nlohmann::json;

namespace {

constexpr std::size_t kHardFrameLimit = 1024 * 1024;  // above it Beast closes the connection (1009)
constexpr std::size_t kMaxQueuedNotices = 16;         // Reject frames waiting for a slow driver
constexpr auto kRejectEventInterval = std::chrono::milliseconds(100);
constexpr double kMaxRate = 100000.0;  // [Hz]

std::string joinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

}  // namespace

bool offersDriverSubprotocol(std::string_view offered) {
  while (!offered.empty()) {
    const auto comma = offered.find(',');
    std::string_view item = offered.substr(0, comma);
    while (!item.empty() && (item.front() == ' ' || item.front() == '\t')) item.remove_prefix(1);
    while (!item.empty() && (item.back() == ' ' || item.back() == '\t')) item.remove_suffix(1);
    if (item == driver::kSubprotocol) return true;
    if (comma == std::string_view::npos) break;
    offered.remove_prefix(comma + 1);
  }
  return false;
}

DriverSession::DriverSession(ServerStream&& stream, Hub& hub, std::shared_ptr<DriverLink> link)
    : ws_(std::move(stream)), hub_(hub), link_(std::move(link)) {}

DriverSession::~DriverSession() {
  releaseLink("connection_closed");
  if (id_ != 0) hub_.remove(id_);
}

void DriverSession::run(http::request<http::string_body> request) {
  ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
  ws_.set_option(websocket::stream_base::decorator([](websocket::response_type& res) {
    res.set(http::field::server, "capstack-server");
    res.set(http::field::sec_websocket_protocol, driver::kSubprotocol);
  }));
  ws_.read_message_max(kHardFrameLimit);
  ws_.auto_fragment(false);
  ws_.binary(true);
  ws_.async_accept(request, beast::bind_front_handler(&DriverSession::onAccept, shared_from_this()));
}

void DriverSession::onAccept(beast::error_code ec) {
  if (ec) return;
  id_ = hub_.add(shared_from_this());
  if (hub_.shuttingDown()) return closeWith(websocket::close_code::going_away, "server shutting down");
  doRead();
}

void DriverSession::doRead() { ws_.async_read(buffer_, beast::bind_front_handler(&DriverSession::onRead, shared_from_this())); }

void DriverSession::onRead(beast::error_code ec, std::size_t bytes) {
  if (ec) {
    // Closed by the driver, reset, or a frame above the hard limit (Beast answered 1009).
    releaseLink(ec == websocket::error::closed ? "closed_by_driver"
                : ec == websocket::error::message_too_big ? "frame_above_hard_limit"
                                                          : "connection_lost");
    return;
  }
  const auto data = buffer_.cdata();
  const std::string_view frame(static_cast<const char*>(data.data()), data.size());
  if (!refused_) {
    driver::Header h;
    if (!ws_.got_binary()) {
      reject("text_frame", "the driver protocol sends binary frames only", bytes);
    } else if (const char* bad = driver::parseHeader(frame, h)) {
      reject(bad, "the frame header is not capstack.driver.v1", bytes);
    } else if (h.type == driver::Type::Hello) {
      if (frame.size() > driver::kMaxHelloBytes) reject("oversized", "a hello is at most 64 KiB", bytes);
      else if (driving_) reject("already_welcomed", "one hello per connection", bytes);
      else handleHello(frame);
    } else if (h.type == driver::Type::Measurement) {
      if (!driving_) reject("not_welcomed", "a measurement before the handshake", bytes);
      else handleMeasurement(frame);
    } else {
      reject("unexpected_type", "a driver sends hello and measurement frames only (type " +
                                    std::to_string(static_cast<unsigned>(h.type)) + ")", bytes);
    }
  }
  buffer_.consume(buffer_.size());
  if (!closing_) doRead();
}

void DriverSession::handleHello(std::string_view frame) {
  driver::Hello hello;
  if (const char* bad = driver::parseHello(frame, hello)) return refuse(bad, std::string("malformed hello: ") + bad);
  if (!link_) return refuse("no_driver_backend", "the server does not run the driver backend (--backend driver)");
  const DriverConfig& config = link_->config();
  if (!config.token.empty() && hello.token != config.token) return refuse("bad_token", "wrong or missing driver token");
  const model::RobotModel& m = link_->model();
  std::vector<std::string> unknown, duplicate, missing;
  std::vector<int> order;
  std::vector<char> seen(static_cast<std::size_t>(m.nq), 0);
  for (const auto& name : hello.joints) {
    const int i = m.qIndex(name);
    if (i < 0) {
      unknown.push_back(name);
    } else if (seen[static_cast<std::size_t>(i)]) {
      duplicate.push_back(name);
    } else {
      seen[static_cast<std::size_t>(i)] = 1;
      order.push_back(i);
    }
  }
  for (int i = 0; i < m.nq; ++i)
    if (!seen[static_cast<std::size_t>(i)]) missing.push_back(m.q_names[static_cast<std::size_t>(i)]);
  if (!unknown.empty() || !duplicate.empty() || !missing.empty()) {
    std::string message;
    if (!unknown.empty()) message += "unknown joints (not in the model '" + m.name + "'): " + joinNames(unknown);
    if (!duplicate.empty()) message += (message.empty() ? "" : "; ") + std::string("joints listed twice: ") + joinNames(duplicate);
    if (!missing.empty()) message += (message.empty() ? "" : "; ") + std::string("missing joints: ") + joinNames(missing);
    return refuse(!unknown.empty() ? "unknown_joints" : !duplicate.empty() ? "duplicate_joints" : "missing_joints", message);
  }
  const double min_rate = 2.0 / config.stale_timeout;
  if (hello.rate < min_rate || hello.rate > kMaxRate)
    return refuse("bad_rate", "rate " + std::to_string(hello.rate) + " Hz: must be in [" + std::to_string(min_rate) + ", " +
                                  std::to_string(kMaxRate) + "] Hz (at least two measurements per measurement timeout of " +
                                  std::to_string(config.stale_timeout) + " s)");
  std::uint64_t holder = 0;
  if (!link_->claim(id_, holder))
    return refuse("driver_connected", "driver connection " + std::to_string(holder) + " is connected: one driver at a time");
  driving_ = true;
  order_ = std::move(order);
  command_.assign(driver::commandBytes(order_.size()), 0);
  doorbell_.emplace(ws_.get_executor(), ::dup(link_->doorbell()));
  std::vector<std::uint8_t> welcome;
  driver::encodeWelcome(welcome, link_->controlRate(), config.stale_timeout, static_cast<std::uint32_t>(order_.size()));
  sendControl(std::move(welcome));
  link_->post({{"event", "driver_connected"}, {"session", id_}, {"joints", order_.size()}, {"rate", hello.rate}});
  waitForCommand();
}

void DriverSession::handleMeasurement(std::string_view frame) {
  const std::size_t n = order_.size();
  if (frame.size() > driver::measurementBytes(n, driver::kHasVelocity | driver::kHasEffort))
    return reject("oversized", "a measurement of " + std::to_string(n) + " joints is at most " +
                                   std::to_string(driver::measurementBytes(n, driver::kHasVelocity | driver::kHasEffort)) + " bytes",
                  frame.size());
  driver::MeasurementView v;
  if (const char* bad = driver::parseMeasurement(frame, n, v))
    return reject(bad, "a measurement of " + std::to_string(n) + " joints with these fields is " +
                           std::to_string(driver::measurementBytes(n, v.fields & (driver::kHasVelocity | driver::kHasEffort))) +
                           " bytes",
                  frame.size());
  DriverMeasurement& m = link_->measurements().back();
  m.sequence = v.sequence;
  m.command_sequence = v.command_sequence;
  m.stamp = v.stamp;
  m.received = unixNow();
  m.status = v.status;
  m.has_qdot = v.qdot != nullptr;
  m.has_effort = v.effort != nullptr;
  m.finite = std::isfinite(v.stamp);
  int bad_joint = -1;
  const char* bad_field = m.finite ? nullptr : "stamp";
  for (std::size_t k = 0; k < n; ++k) {
    const auto i = static_cast<Eigen::Index>(order_[k]);
    m.q[i] = driver::MeasurementView::value(v.q, k);
    if (v.qdot) m.qdot[i] = driver::MeasurementView::value(v.qdot, k);
    if (v.effort) m.effort[i] = driver::MeasurementView::value(v.effort, k);
    const bool ok = std::isfinite(m.q[i]) && (!v.qdot || std::isfinite(m.qdot[i])) && (!v.effort || std::isfinite(m.effort[i]));
    if (!ok && m.finite) {
      m.finite = false;
      bad_joint = order_[k];
      bad_field = !std::isfinite(m.q[i]) ? "q" : (v.qdot && !std::isfinite(m.qdot[i])) ? "qdot" : "effort";
    }
  }
  // A non-finite measurement still goes to the control loop, which holds the robot on it
  // (robot fault measurement_not_finite) without applying it.
  link_->measurements().publish();
  if (!m.finite) link_->markNotFinite();
  ++measurements_;
  if (!m.finite)
    reject("not_finite", std::string("non-finite ") + bad_field +
                             (bad_joint >= 0 ? " of joint " + link_->model().q_names[static_cast<std::size_t>(bad_joint)] : std::string()),
           frame.size());
}

void DriverSession::refuse(const std::string& reason, const std::string& message) {
  refused_ = true;
  std::vector<std::uint8_t> frame;
  driver::encodeNotice(frame, driver::Type::Refuse, reason, message);
  sendControl(std::move(frame));
  if (link_) link_->post({{"event", "driver_refused"}, {"session", id_}, {"reason", reason}, {"message", message}});
  closeWith(websocket::close_code::policy_error, reason);
}

void DriverSession::reject(const char* reason, const std::string& message, std::size_t bytes) {
  ++rejected_;
  if (control_.size() < kMaxQueuedNotices) {
    std::vector<std::uint8_t> frame;
    driver::encodeNotice(frame, driver::Type::Reject, reason, message);
    sendControl(std::move(frame));
  }
  const auto now = std::chrono::steady_clock::now();
  if (link_ && now - last_reject_event_ >= kRejectEventInterval) {
    last_reject_event_ = now;
    link_->post({{"event", "driver_frame_rejected"}, {"session", id_}, {"reason", reason}, {"message", message},
                 {"bytes", bytes}, {"count", rejected_ - rejected_reported_}});
    rejected_reported_ = rejected_;
  }
}

void DriverSession::waitForCommand() {
  doorbell_->async_read_some(net::buffer(&rings_, sizeof rings_), [self = shared_from_this()](beast::error_code ec, std::size_t) {
    if (ec || !self->driving_) return;
    self->command_pending_ = true;
    self->doWrite();
    self->waitForCommand();
  });
}

void DriverSession::sendControl(std::vector<std::uint8_t> frame) {
  control_.push_back(std::move(frame));
  doWrite();
}

void DriverSession::doWrite() {
  if (writing_) return;
  const std::vector<std::uint8_t>* out = nullptr;
  if (!control_.empty()) {
    writing_frame_ = std::move(control_.front());
    control_.pop_front();
    out = &writing_frame_;
  } else if (command_pending_ && driving_ && !closing_) {
    command_pending_ = false;
    auto& slot = link_->commands();
    if (!slot.take()) return;
    const DriverCommand& c = slot.front();
    driver::encodeCommand(command_, c.sequence, c.stamp, c.q.data(), c.qdot.data(), order_);
    out = &command_;
  } else {
    if (closing_ && !close_sent_) {
      ws_.async_close(websocket::close_reason(close_code_, close_reason_), [self = shared_from_this()](beast::error_code) {});
      close_sent_ = true;
    }
    return;
  }
  writing_ = true;
  ws_.binary(true);
  ws_.async_write(net::buffer(*out), [self = shared_from_this()](beast::error_code ec, std::size_t) {
    self->writing_ = false;
    if (ec) {
      self->releaseLink("connection_lost");
      return;
    }
    self->doWrite();
  });
}

void DriverSession::closeWith(websocket::close_code code, const std::string& reason) {
  if (closing_) return;
  closing_ = true;
  close_code_ = code;
  close_reason_ = reason;
  doWrite();
}

void DriverSession::shutdown() {
  net::post(ws_.get_executor(), [self = shared_from_this()] {
    self->releaseLink("server_shutdown");
    self->closeWith(websocket::close_code::going_away, "server shutting down");
  });
}

void DriverSession::releaseLink(const char* reason) {
  if (!driving_) return;
  driving_ = false;
  if (doorbell_) {
    beast::error_code ignored;
    doorbell_->close(ignored);
  }
  link_->release(id_);
  link_->post({{"event", "driver_disconnected"}, {"session", id_}, {"reason", reason}, {"measurements", measurements_},
               {"rejected", rejected_}});
}

}  // namespace capstack::server
