#pragma once
// One client speaking the Foxglove WebSocket protocol (subprotocol foxglove.websocket.v1 or
// foxglove.sdk.v1; docs/foxglove.md): serverInfo and advertise on connect, subscriptions with
// binary message data, status messages, and client publishing, which becomes native commands
// for the control loop under the native operator rules. Per subscription the latest value wins
// while the connection is busy (events keep a short queue); drops are counted and reported.

#include "foxglove/channels.hpp"
#include "net/hub.hpp"
#include "net/server_stream.hpp"
#include "net/session.hpp"

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <array>
#include <atomic>
#include <chrono>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace capstack::foxglove {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = boost::asio::ip::tcp;
using server::SharedText;

// The subprotocol to answer for a Sec-WebSocket-Protocol request header (a comma-separated list),
// the client's first one we speak; nullopt: not a Foxglove client.
std::optional<std::string> chooseSubprotocol(std::string_view offered);

class FoxgloveSession : public server::Session, public std::enable_shared_from_this<FoxgloveSession> {
 public:
  FoxgloveSession(server::ServerStream&& stream, server::Hub& hub, std::string subprotocol);
  ~FoxgloveSession() override;

  void run(http::request<http::string_body> request);

  std::uint64_t id() const override { return id_; }
  void deliver(SharedText message) override;
  void shutdown() override;
  bool wantsEvents() const override;
  void offer(const server::SharedFrame& frame) override;

 private:
  struct Pending {
    SharedText payload;
    std::uint64_t stamp_ns = 0;
  };
  struct Subscription {
    bool active = false;
    std::uint32_t id = 0;
    std::deque<Pending> pending;
    std::uint64_t dropped = 0;  // since the last report
  };

  void takeFrame(const server::StreamFrame& frame);
  void onAccept(beast::error_code ec);
  void doRead();
  void onRead(beast::error_code ec, std::size_t bytes);
  void handleText(std::string_view text);
  void handleBinary(std::string_view data);
  void subscribe(const nlohmann::json& m);
  void unsubscribe(const nlohmann::json& m);
  void clientAdvertise(const nlohmann::json& m);
  void clientUnadvertise(const nlohmann::json& m);
  void reply(const nlohmann::json& loop_message);
  void status(int level, const std::string& message);
  void sendText(std::string text);
  void push(Topic topic, Pending message);
  void reportDrops();
  void doWrite();
  void onWrite(bool channel_message, beast::error_code ec, std::size_t bytes);
  void startClose();
  void closeAsSlow();
  bool takeToken();
  void updateMask();

  websocket::stream<server::ServerStream> ws_;
  server::Hub& hub_;
  std::string subprotocol_;
  beast::flat_buffer buffer_;
  std::uint64_t id_ = 0;
  // Strand only.
  std::deque<SharedText> control_;  // serverInfo, advertise, status: never dropped
  std::array<Subscription, kTopicCount> subs_;
  std::map<std::uint32_t, std::string> client_channels_;  // client channel id → topic
  std::size_t next_topic_ = 0;                            // round robin over the subscriptions
  SharedText writing_;
  std::array<std::uint8_t, 13> header_{};
  bool writing_now_ = false, open_ = false, closing_ = false, close_requested_ = false;
  std::uint64_t published_ = 0;
  std::uint64_t last_seq_ = 0;  // the newest frame taken
  double tokens_ = 0.0;
  std::chrono::steady_clock::time_point refilled_, drops_reported_;
  // Read by the fan-out: one bit per Topic with an active subscription (also counted in the hub).
  std::atomic<std::uint32_t> subscribed_{0};
};

}  // namespace capstack::foxglove
