#include "net/websocket_session.hpp"

#include "perception/marker_worker.hpp"
#include "protocol/command.hpp"
#include "state/unix_time.hpp"

#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>

#include <algorithm>
#include <cmath>
#include <optional>
#include <chrono>

namespace capstack::server {

namespace net = boost::asio;
using nlohmann::json;

WebSocketSession::WebSocketSession(ServerStream&& stream, Hub& hub) : ws_(std::move(stream)), hub_(hub) {
  tokens_ = 2.0 * hub_.options().max_commands_per_second;
  refilled_ = std::chrono::steady_clock::now();
}

WebSocketSession::~WebSocketSession() {
  if (id_ != 0) {
    hub_.remove(id_);
    hub_.loop().sessionClosed(id_);
    hub_.metrics().clients.fetch_sub(1, std::memory_order_relaxed);
  }
}

void WebSocketSession::run(http::request<http::string_body> request) {
  ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
  ws_.set_option(websocket::stream_base::decorator(
      [](websocket::response_type& res) { res.set(http::field::server, "capstack-server"); }));
  // Above this Beast fails the connection (1009); between the soft and the hard limit the client
  // gets an error and stays connected.
  ws_.read_message_max(16 * hub_.options().max_message_bytes);
  // One WebSocket frame per message, written in one go. Beast's default splits messages above
  // 4 KiB into frames written one after the other, each a separate send() and trip through the
  // io_context: a 5 KB state frame cost two syscalls and two wake-ups of its reader.
  ws_.auto_fragment(false);
  // A small kernel send buffer keeps a slow client's backlog in our latest-value slot (where
  // stale frames are dropped) instead of megabytes of old frames in the socket.
  beast::error_code ignored;
  beast::get_lowest_layer(ws_).socket().set_option(net::socket_base::send_buffer_size(64 * 1024), ignored);
  ws_.async_accept(request, beast::bind_front_handler(&WebSocketSession::onAccept, shared_from_this()));
}

void WebSocketSession::onAccept(beast::error_code ec) {
  if (ec) return;
  if (hub_.shuttingDown()) {
    startClose();
    return;
  }
  open_ = true;
  id_ = hub_.add(shared_from_this());
  hub_.metrics().clients.fetch_add(1, std::memory_order_relaxed);
  hub_.metrics().clients_total.fetch_add(1, std::memory_order_relaxed);
  const auto& o = hub_.options();
  json hello{{"type", "hello"},
             {"protocol", protocol::kProtocolVersion},
             {"server", "capstack-server 0.1.0"},
             {"session", id_},
             {"role", "observer"},
             {"token_required", !o.token.empty()},
             {"rate", o.rate},
             {"stream_rate", o.stream_rate},
             {"lease_timeout", o.lease_timeout},
             {"max_message_bytes", o.max_message_bytes},
             {"max_commands_per_second", o.max_commands_per_second},
             {"model", hub_.loop().modelSummary()}};
  reply(hello);
  doRead();
}

void WebSocketSession::doRead() {
  // The operator may send camera images (binary frames), which may be larger than the text hard
  // limit; for text frames onRead keeps that limit itself.
  const std::size_t text_max = 16 * hub_.options().max_message_bytes;
  ws_.read_message_max(hub_.loop().operatorSession() == id_ ? std::max(text_max, hub_.options().max_image_bytes + 4096 + 4)
                                                            : text_max);
  ws_.async_read(buffer_, beast::bind_front_handler(&WebSocketSession::onRead, shared_from_this()));
}

void WebSocketSession::onRead(beast::error_code ec, std::size_t bytes) {
  if (ec) return;  // closed, too big (Beast sent 1009), or reset: the session ends
  if (ws_.got_text() && bytes > 16 * hub_.options().max_message_bytes) {
    // Beyond the text hard limit (possible only while the operator's image limit is in force).
    buffer_.consume(buffer_.size());
    if (!closing_) {
      closing_ = true;
      ws_.async_close(websocket::close_reason(websocket::close_code::too_big, "message too big"),
                      [self = shared_from_this()](beast::error_code) {});
    }
    return;
  }
  if (!ws_.got_text()) {
    const auto data = buffer_.cdata();
    handleImage(std::string_view(static_cast<const char*>(data.data()), data.size()));
  } else if (bytes > hub_.options().max_message_bytes) {
    reply({{"type", "error"}, {"id", nullptr}, {"command", ""}, {"code", "message_too_large"},
           {"message", "message of " + std::to_string(bytes) + " bytes exceeds the limit of " +
                           std::to_string(hub_.options().max_message_bytes)}});
    hub_.metrics().commands_rejected.fetch_add(1, std::memory_order_relaxed);
  } else {
    const auto data = buffer_.cdata();
    handle(std::string_view(static_cast<const char*>(data.data()), data.size()));
  }
  buffer_.consume(buffer_.size());
  if (!closing_) doRead();
}

bool WebSocketSession::takeToken() {
  const double rate = hub_.options().max_commands_per_second;
  const auto now = std::chrono::steady_clock::now();
  tokens_ = std::min(2.0 * rate, tokens_ + rate * std::chrono::duration<double>(now - refilled_).count());
  refilled_ = now;
  if (tokens_ < 1.0) return false;
  tokens_ -= 1.0;
  return true;
}

void WebSocketSession::handle(std::string_view text) {
  auto error = [&](const json& id, const std::string& type, const std::string& code, const std::string& message) {
    hub_.metrics().commands_rejected.fetch_add(1, std::memory_order_relaxed);
    reply({{"type", "error"}, {"id", id}, {"command", type}, {"code", code}, {"message", message}});
  };
  if (!takeToken()) {
    error(nullptr, "", "rate_limited",
          "more than " + std::to_string(static_cast<long long>(hub_.options().max_commands_per_second)) + " commands per second");
    return;
  }
  auto parsed = protocol::parseCommand(text);
  if (auto* e = std::get_if<protocol::ParseError>(&parsed)) {
    error(e->id, e->type, e->code, e->message);
    return;
  }
  auto& m = std::get<protocol::Message>(parsed);
  m.received = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  if (!hub_.options().record.empty() && protocol::isRecorded(m.command)) m.raw = std::make_shared<const std::string>(text);
  if (const auto* s = std::get_if<protocol::Subscribe>(&m.command)) {
    const double stream = hub_.options().stream_rate;
    if (s->rate > stream) {
      error(m.id, m.type, "out_of_range", "rate: at most the stream rate (" + std::to_string(stream) + " Hz)");
      return;
    }
    want_state_ = s->state;
    want_events_ = s->events;
    rate_ = s->rate;
    hub_.metrics().commands_accepted.fetch_add(1, std::memory_order_relaxed);
    reply({{"type", "ack"}, {"id", m.id}, {"command", m.type}, {"state", s->state}, {"events", s->events},
           {"rate", s->rate > 0 ? s->rate : stream}});
    return;
  }
  const json id = m.id;
  const std::string type = m.type;
  if (!hub_.loop().submit(id_, std::move(m))) error(id, type, "busy", "the control loop's command queue is full");
}

// A camera image: [uint32 LE header length N][N bytes of JSON header][PNG or JPEG bytes]
// (docs/protocol.md, "Camera images").
void WebSocketSession::handleImage(std::string_view frame) {
  auto error = [&](const json& id, const std::string& code, const std::string& message) {
    hub_.metrics().commands_rejected.fetch_add(1, std::memory_order_relaxed);
    reply({{"type", "error"}, {"id", id}, {"command", "image"}, {"code", code}, {"message", message}});
  };
  if (!takeToken()) {
    error(nullptr, "rate_limited",
          "more than " + std::to_string(static_cast<long long>(hub_.options().max_commands_per_second)) + " commands per second");
    return;
  }
  constexpr std::size_t kMaxHeader = 4096;
  if (frame.size() < 4) return error(nullptr, "invalid_message", "a binary frame is [uint32 LE header length][JSON header][image]");
  const auto* b = reinterpret_cast<const unsigned char*>(frame.data());
  const std::size_t n = std::size_t{b[0]} | std::size_t{b[1]} << 8 | std::size_t{b[2]} << 16 | std::size_t{b[3]} << 24;
  if (n > kMaxHeader || n > frame.size() - 4)
    return error(nullptr, "invalid_message", "binary frame: header length " + std::to_string(n) + " exceeds the frame or " +
                                                 std::to_string(kMaxHeader) + " bytes");
  const json header = json::parse(frame.substr(4, n), nullptr, false);
  if (header.is_discarded() || !header.is_object()) return error(nullptr, "parse_error", "binary frame: the header is not a JSON object");
  json id = nullptr;
  if (const auto it = header.find("id"); it != header.end()) {
    if (!it->is_string() && !it->is_number_integer()) return error(nullptr, "invalid_field", "id: expected a string or an integer");
    id = *it;
  }
  const auto type = header.find("type");
  if (type == header.end() || !type->is_string() || *type != "image")
    return error(id, "unknown_type", "a binary frame's header needs \"type\": \"image\"");
  const auto camera = header.find("camera");
  if (camera == header.end() || !camera->is_string() || camera->get_ref<const std::string&>().empty() ||
      camera->get_ref<const std::string&>().size() > 256)
    return error(id, "invalid_field", "camera: expected the name of a scenario camera");
  std::optional<double> stamp;
  if (const auto it = header.find("stamp"); it != header.end() && !it->is_null()) {
    if (!it->is_number() || !std::isfinite(it->get<double>()) || it->get<double>() < 0.0)
      return error(id, "invalid_field", "stamp: expected the capture time in Unix seconds");
    stamp = it->get<double>();
  }
  MarkerWorker* markers = hub_.markers();
  if (!markers) return error(id, "not_supported", "the scenario has no cameras (perception.cameras)");
  if (hub_.loop().operatorSession() != id_) return error(id, "not_operator", "'image' needs the operator role (take_operator first)");
  const std::size_t size = frame.size() - 4 - n;
  if (size > hub_.options().max_image_bytes)
    return error(id, "message_too_large", "image of " + std::to_string(size) + " bytes exceeds the limit of " +
                                              std::to_string(hub_.options().max_image_bytes));
  auto bytes = std::make_shared<const std::string>(frame.substr(4 + n));
  std::string message;
  const std::string& name = camera->get_ref<const std::string&>();
  if (const std::string code = markers->offerEncoded(name, std::move(bytes), stamp, message); !code.empty())
    return error(id, code, message);
  hub_.metrics().commands_accepted.fetch_add(1, std::memory_order_relaxed);
  reply({{"type", "ack"}, {"id", id}, {"command", "image"}, {"camera", name}, {"bytes", size}});
}

void WebSocketSession::reply(const json& message) {
  enqueue(std::make_shared<const std::string>(message.dump(-1, ' ', false, json::error_handler_t::replace)));
}

void WebSocketSession::offer(const SharedFrame& frame) {
  if (!want_state_.load(std::memory_order_relaxed)) return;
  net::dispatch(ws_.get_executor(), [self = shared_from_this(), frame] { self->takeState(*frame); });
}

// Strand only. Latest value wins: an unsent older frame is replaced (dropped, counted).
void WebSocketSession::takeState(const StreamFrame& frame) {
  if (!open_ || closing_ || !want_state_.load(std::memory_order_relaxed)) return;
  if (frame.seq <= last_seq_) {  // not expected (a session's lane hands it the frames in order)
    hub_.metrics().frames_dropped.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  last_seq_ = frame.seq;
  const double rate = rate_.load(std::memory_order_relaxed);
  const double stream = hub_.options().stream_rate;
  if (rate > 0.0 && rate < stream) {
    if (frame.time + 0.5 / hub_.options().rate < next_state_time_) return;
    next_state_time_ = std::max(next_state_time_ + 1.0 / rate, frame.time + 1.0 / rate - 1.0 / stream);
  }
  hub_.metrics().stream_dispatch_seconds.observe(unixNow() - frame.stamp);
  if (state_) hub_.metrics().frames_dropped.fetch_add(1, std::memory_order_relaxed);
  state_ = frame.native;
  state_stamp_ = frame.stamp;
  doWrite();
}

void WebSocketSession::deliver(SharedText message) {
  net::post(ws_.get_executor(), [self = shared_from_this(), message = std::move(message)]() mutable {
    if (self->open_) self->enqueue(std::move(message));
  });
}

void WebSocketSession::shutdown() {
  net::post(ws_.get_executor(), [self = shared_from_this()] {
    self->close_requested_ = true;
    if (!self->writing_) self->startClose();
  });
}

// Strand only.
void WebSocketSession::enqueue(SharedText message) {
  if (closing_) return;
  if (queue_.size() >= hub_.options().max_queued_messages) {
    // The client does not read: its acks and events may not be dropped, so it goes. A close frame
    // could not get through a full socket either, so close the TCP connection.
    hub_.metrics().clients_closed_slow.fetch_add(1, std::memory_order_relaxed);
    closing_ = true;
    queue_.clear();
    state_.reset();
    beast::error_code ignored;
    beast::get_lowest_layer(ws_).socket().shutdown(tcp::socket::shutdown_both, ignored);
    beast::get_lowest_layer(ws_).socket().close(ignored);
    return;
  }
  queue_.push_back(std::move(message));
  doWrite();
}

void WebSocketSession::doWrite() {
  if (writing_ || closing_) return;
  if (!queue_.empty()) {
    writing_ = std::move(queue_.front());
    queue_.pop_front();
    writing_state_ = false;
  } else if (state_) {
    writing_ = std::move(state_);
    state_.reset();
    writing_state_ = true;
    writing_stamp_ = state_stamp_;
  } else {
    if (close_requested_) startClose();
    return;
  }
  ws_.text(true);
  ws_.async_write(net::buffer(*writing_), beast::bind_front_handler(&WebSocketSession::onWrite, shared_from_this()));
}

void WebSocketSession::onWrite(beast::error_code ec, std::size_t /*bytes*/) {
  writing_.reset();
  if (ec) {
    closing_ = true;
    return;
  }
  if (writing_state_) {
    hub_.metrics().frames_sent.fetch_add(1, std::memory_order_relaxed);
    hub_.metrics().stream_written_seconds.observe(unixNow() - writing_stamp_);
  } else {
    hub_.metrics().messages_sent.fetch_add(1, std::memory_order_relaxed);
  }
  doWrite();
}

void WebSocketSession::startClose() {
  if (closing_) return;
  closing_ = true;
  ws_.async_close(websocket::close_reason(websocket::close_code::going_away, "server shutting down"),
                  [self = shared_from_this()](beast::error_code) {});
}

}  // namespace capstack::server
