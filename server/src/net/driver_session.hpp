#pragma once
// One connection speaking the driver protocol, WebSocket subprotocol capstack.driver.v1
// (docs/driver.md), to the `driver` backend's DriverLink: the handshake (token, joint names
// mapped onto the model, rate), then measurements in and commands out. Commands are sent when the
// control thread rings the link's doorbell, always the newest one (a slow connection skips
// commands rather than queueing them). Bad frames are rejected with an event and a Reject frame
// to the driver; the connection stays. Registered with the hub only so that a shutdown closes it.

#include "net/hub.hpp"
#include "net/server_stream.hpp"
#include "net/session.hpp"
#include "robot/driver_protocol.hpp"
#include "robot/driver_robot.hpp"

#include <boost/asio/posix/stream_descriptor.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace capstack::server {

// True when the Sec-WebSocket-Protocol header (a comma-separated list) offers capstack.driver.v1.
bool offersDriverSubprotocol(std::string_view offered);

class DriverSession : public Session, public std::enable_shared_from_this<DriverSession> {
 public:
  // link: null when the server runs another backend (the driver is then refused with a reason).
  DriverSession(ServerStream&& stream, Hub& hub, std::shared_ptr<DriverLink> link);
  ~DriverSession() override;

  void run(boost::beast::http::request<boost::beast::http::string_body> request);

  std::uint64_t id() const override { return id_; }
  void deliver(SharedText /*message*/) override {}  // the driver gets no operator events
  void shutdown() override;
  bool wantsEvents() const override { return false; }
  void offer(const SharedFrame& /*frame*/) override {}  // nor state frames

 private:
  void onAccept(boost::beast::error_code ec);
  void doRead();
  void onRead(boost::beast::error_code ec, std::size_t bytes);
  void handleHello(std::string_view frame);
  void handleMeasurement(std::string_view frame);
  void refuse(const std::string& reason, const std::string& message);
  void reject(const char* reason, const std::string& message, std::size_t bytes);
  void waitForCommand();
  void sendControl(std::vector<std::uint8_t> frame);
  void doWrite();
  void closeWith(boost::beast::websocket::close_code code, const std::string& reason);
  void releaseLink(const char* reason);

  boost::beast::websocket::stream<ServerStream> ws_;
  Hub& hub_;
  std::shared_ptr<DriverLink> link_;
  boost::beast::flat_buffer buffer_;
  std::uint64_t id_ = 0;
  bool driving_ = false, writing_ = false, closing_ = false, close_sent_ = false, command_pending_ = false, refused_ = false;
  boost::beast::websocket::close_code close_code_ = boost::beast::websocket::close_code::normal;
  std::string close_reason_;
  std::optional<boost::asio::posix::stream_descriptor> doorbell_;
  std::uint64_t rings_ = 0;
  std::vector<int> order_;  // driver joint k → model q index
  std::vector<std::uint8_t> command_, writing_frame_;
  std::deque<std::vector<std::uint8_t>> control_;  // welcome, refuse, reject: sent before commands
  std::uint64_t measurements_ = 0, rejected_ = 0, rejected_reported_ = 0;
  std::chrono::steady_clock::time_point last_reject_event_{};
  std::string hello_joints_;  // for the connected event
};

}  // namespace capstack::server
