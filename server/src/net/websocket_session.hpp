#pragma once
// One WebSocket client: reads commands, answers locally what needs no controller (subscribe,
// malformed input, rate limits), forwards the rest to the control loop, and writes from two
// lanes — a latest-value slot for state frames and a bounded queue for acks and events.

#include "net/hub.hpp"
#include "net/server_stream.hpp"
#include "net/session.hpp"

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <atomic>
#include <chrono>
#include <deque>
#include <memory>
#include <string>

namespace capstack::server {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = boost::asio::ip::tcp;


// The native JSON protocol (docs/protocol.md).
class WebSocketSession : public Session, public std::enable_shared_from_this<WebSocketSession> {
 public:
  WebSocketSession(ServerStream&& stream, Hub& hub);
  ~WebSocketSession() override;

  void run(http::request<http::string_body> request);

  // Thread-safe: they post to the session's strand.
  void deliver(SharedText message) override;
  void shutdown() override;

  std::uint64_t id() const override { return id_; }
  bool wantsEvents() const override { return want_events_.load(std::memory_order_relaxed); }
  // Any thread (the hub's fan-out on an io thread): the strand takes the frame when the
  // subscribed rate wants one.
  void offer(const SharedFrame& frame) override;

 private:
  void takeState(const StreamFrame& frame);
  void onAccept(beast::error_code ec);
  void doRead();
  void onRead(beast::error_code ec, std::size_t bytes);
  void handle(std::string_view text);
  void handleImage(std::string_view frame);
  void reply(const nlohmann::json& message);
  void enqueue(SharedText message);
  void doWrite();
  void onWrite(beast::error_code ec, std::size_t bytes);
  void startClose();
  bool takeToken();

  websocket::stream<ServerStream> ws_;
  Hub& hub_;
  beast::flat_buffer buffer_;
  std::uint64_t id_ = 0;
  std::deque<SharedText> queue_;
  SharedText state_, writing_;
  double state_stamp_ = 0.0, writing_stamp_ = 0.0;  // their tick's stamp [Unix s]
  bool writing_state_ = false, close_requested_ = false, closing_ = false, open_ = false;
  std::atomic<bool> want_state_{true}, want_events_{true};
  std::atomic<double> rate_{0.0};
  double tokens_ = 0.0;
  std::chrono::steady_clock::time_point refilled_;
  // Strand only: the newest frame's seq taken and the control time of the next frame wanted at
  // the subscribed rate.
  std::uint64_t last_seq_ = 0;
  double next_state_time_ = 0.0;
};

}  // namespace capstack::server
