#include "foxglove/session.hpp"

#include "foxglove/client_publish.hpp"
#include "foxglove/encoder.hpp"
#include "protocol/command.hpp"

#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>

#include <chrono>
#include <cstring>

namespace capstack::foxglove {

namespace net = boost::asio;
using nlohmann::json;
namespace protocol = server::protocol;

namespace {

constexpr int kInfo = 0, kWarning = 1, kError = 2;

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// Identifies this server process, so a client can tell a reconnection from a restarted server.
const std::string& instanceId() {
  static const std::string id = std::to_string(
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch()).count());
  return id;
}

std::uint64_t unixNs() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count());
}

// Depth-limited parse: values nested deeper than the native limit are discarded and flagged.
json parseLimited(std::string_view text, bool& too_deep) {
  too_deep = false;
  const json::parser_callback_t limit = [&](int depth, json::parse_event_t, json&) {
    if (depth <= protocol::kMaxDepth) return true;
    too_deep = true;
    return false;
  };
  return json::parse(text, limit, false);
}

bool isUint32(const json& j) { return j.is_number_unsigned() && j.get<std::uint64_t>() <= 0xffffffffULL; }

template <class T>
void putLE(std::uint8_t* at, T v) {
  for (std::size_t i = 0; i < sizeof(T); ++i) at[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

}  // namespace

std::optional<std::string> chooseSubprotocol(std::string_view offered) {
  while (!offered.empty()) {
    const auto comma = offered.find(',');
    const std::string_view item = trim(offered.substr(0, comma));
    for (const auto p : kSubprotocols)
      if (item == p) return std::string(p);
    if (comma == std::string_view::npos) break;
    offered.remove_prefix(comma + 1);
  }
  return std::nullopt;
}

FoxgloveSession::FoxgloveSession(server::ServerStream&& stream, server::Hub& hub, std::string subprotocol)
    : ws_(std::move(stream)), hub_(hub), subprotocol_(std::move(subprotocol)) {
  tokens_ = 2.0 * hub_.options().max_commands_per_second;
  refilled_ = drops_reported_ = std::chrono::steady_clock::now();
}

FoxgloveSession::~FoxgloveSession() {
  hub_.changeSubscriptions(subscribed_.load(std::memory_order_relaxed), 0);
  if (id_ != 0) {
    hub_.remove(id_);
    hub_.loop().sessionClosed(id_);
    hub_.metrics().clients.fetch_sub(1, std::memory_order_relaxed);
    hub_.metrics().foxglove_sessions.fetch_sub(1, std::memory_order_relaxed);
  }
}

void FoxgloveSession::run(http::request<http::string_body> request) {
  ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
  ws_.set_option(websocket::stream_base::decorator([proto = subprotocol_](websocket::response_type& res) {
    res.set(http::field::server, "capstack-server");
    res.set(http::field::sec_websocket_protocol, proto);
  }));
  ws_.read_message_max(16 * hub_.options().max_message_bytes);
  // One WebSocket frame per message, written in one go. Beast's default splits messages above
  // 4 KiB into frames written one after the other, each a separate send() and trip through the
  // io_context: a 5 KB state frame cost two syscalls and two wake-ups of its reader.
  ws_.auto_fragment(false);
  beast::error_code ignored;
  beast::get_lowest_layer(ws_).socket().set_option(net::socket_base::send_buffer_size(64 * 1024), ignored);
  ws_.async_accept(request, beast::bind_front_handler(&FoxgloveSession::onAccept, shared_from_this()));
}

void FoxgloveSession::onAccept(beast::error_code ec) {
  if (ec) return;
  if (hub_.shuttingDown()) {
    startClose();
    return;
  }
  open_ = true;
  id_ = hub_.add(shared_from_this());
  auto& m = hub_.metrics();
  m.clients.fetch_add(1, std::memory_order_relaxed);
  m.clients_total.fetch_add(1, std::memory_order_relaxed);
  m.foxglove_sessions.fetch_add(1, std::memory_order_relaxed);
  m.foxglove_sessions_total.fetch_add(1, std::memory_order_relaxed);
  const auto& o = hub_.options();
  const auto& model = hub_.loop().modelSummary();
  const json info{{"op", "serverInfo"},
                  {"name", "capstack-server 0.1.0"},
                  {"capabilities", {"clientPublish"}},
                  {"supportedEncodings", {"json"}},
                  {"metadata",
                   {{"subprotocol", subprotocol_},
                    {"session", std::to_string(id_)},
                    {"robot", model.value("robot", "")},
                    {"scenario", model.value("scenario", "")},
                    {"token_required", o.token.empty() ? "false" : "true"},
                    {"lease_timeout", std::to_string(o.lease_timeout)},
                    {"stream_rate", std::to_string(o.stream_rate)},
                    {"native_protocol", std::to_string(protocol::kProtocolVersion)}}},
                  {"sessionId", instanceId()}};
  sendText(info.dump(-1, ' ', false, json::error_handler_t::replace));
  static const std::string advertise = advertiseMessage();
  sendText(advertise);
  doRead();
}

void FoxgloveSession::doRead() {
  ws_.async_read(buffer_, beast::bind_front_handler(&FoxgloveSession::onRead, shared_from_this()));
}

void FoxgloveSession::onRead(beast::error_code ec, std::size_t bytes) {
  if (ec) {  // closed, too big (Beast sent 1009), or reset: the session ends
    closing_ = true;
    return;
  }
  const auto data = buffer_.cdata();
  const std::string_view view(static_cast<const char*>(data.data()), data.size());
  if (bytes > hub_.options().max_message_bytes) {
    hub_.metrics().commands_rejected.fetch_add(1, std::memory_order_relaxed);
    status(kError, "message of " + std::to_string(bytes) + " bytes exceeds the limit of " +
                       std::to_string(hub_.options().max_message_bytes));
  } else if (!takeToken()) {
    hub_.metrics().commands_rejected.fetch_add(1, std::memory_order_relaxed);
    status(kError, "rate limited: more than " + std::to_string(static_cast<long long>(hub_.options().max_commands_per_second)) +
                       " messages per second");
  } else if (ws_.got_text()) {
    handleText(view);
  } else {
    handleBinary(view);
  }
  buffer_.consume(buffer_.size());
  if (!closing_) doRead();
}

bool FoxgloveSession::takeToken() {
  const double rate = hub_.options().max_commands_per_second;
  const auto now = std::chrono::steady_clock::now();
  tokens_ = std::min(2.0 * rate, tokens_ + rate * std::chrono::duration<double>(now - refilled_).count());
  refilled_ = now;
  if (tokens_ < 1.0) return false;
  tokens_ -= 1.0;
  return true;
}

void FoxgloveSession::handleText(std::string_view text) {
  bool too_deep = false;
  const json m = parseLimited(text, too_deep);
  if (too_deep) return status(kError, "JSON nested deeper than " + std::to_string(protocol::kMaxDepth));
  if (m.is_discarded() || !m.is_object()) return status(kError, "expected a JSON object with an \"op\"");
  const auto op_it = m.find("op");
  if (op_it == m.end() || !op_it->is_string()) return status(kError, "expected a JSON object with an \"op\"");
  const std::string op = *op_it;
  if (op == "subscribe") return subscribe(m);
  if (op == "unsubscribe") return unsubscribe(m);
  if (op == "advertise") return clientAdvertise(m);
  if (op == "unadvertise") return clientUnadvertise(m);
  status(kError, "op '" + op.substr(0, 64) + "' is not supported (capabilities: clientPublish)");
}

void FoxgloveSession::subscribe(const json& m) {
  const auto it = m.find("subscriptions");
  if (it == m.end() || !it->is_array()) return status(kError, "subscribe: expected \"subscriptions\": [{id, channelId}]");
  for (const auto& s : *it) {
    if (!s.is_object() || !isUint32(s.value("id", json())) || !s.contains("channelId") || !s["channelId"].is_number_unsigned()) {
      status(kError, "subscribe: each subscription needs an unsigned 32-bit \"id\" and a \"channelId\"");
      continue;
    }
    const auto sub_id = s["id"].get<std::uint32_t>();
    const auto channel = s["channelId"].get<std::uint64_t>();
    const auto topic = topicOfChannel(channel);
    if (!topic) {
      status(kError, "subscribe: no channel " + std::to_string(channel));
      continue;
    }
    bool reused = false;
    for (const auto& existing : subs_) reused = reused || (existing.active && existing.id == sub_id);
    auto& sub = subs_[static_cast<std::size_t>(*topic)];
    if (reused) {
      status(kError, "subscribe: subscription id " + std::to_string(sub_id) + " is in use");
    } else if (sub.active) {
      status(kError, "subscribe: channel " + std::to_string(channel) + " is already subscribed (subscription " +
                         std::to_string(sub.id) + ")");
    } else {
      sub.active = true;
      sub.id = sub_id;
      sub.pending.clear();
      sub.dropped = 0;
    }
  }
  updateMask();
}

void FoxgloveSession::unsubscribe(const json& m) {
  const auto it = m.find("subscriptionIds");
  if (it == m.end() || !it->is_array()) return status(kError, "unsubscribe: expected \"subscriptionIds\": [id, ...]");
  for (const auto& id : *it) {
    bool found = false;
    for (auto& sub : subs_)
      if (sub.active && isUint32(id) && sub.id == id.get<std::uint32_t>()) {
        sub.active = false;
        sub.pending.clear();
        found = true;
      }
    if (!found) status(kWarning, "unsubscribe: no subscription " + id.dump());
  }
  updateMask();
}

void FoxgloveSession::updateMask() {
  std::uint32_t mask = 0;
  for (std::size_t t = 0; t < kTopicCount; ++t)
    if (subs_[t].active) mask |= 1u << t;
  const std::uint32_t old = subscribed_.exchange(mask, std::memory_order_relaxed);
  hub_.changeSubscriptions(old & ~mask, mask & ~old);
}

void FoxgloveSession::clientAdvertise(const json& m) {
  const auto it = m.find("channels");
  if (it == m.end() || !it->is_array()) return status(kError, "advertise: expected \"channels\": [{id, topic, encoding, schemaName}]");
  for (const auto& c : *it) {
    if (!c.is_object() || !isUint32(c.value("id", json())) || !c.value("topic", json()).is_string()) {
      status(kError, "advertise: each channel needs an unsigned 32-bit \"id\" and a \"topic\"");
      continue;
    }
    const auto id = c["id"].get<std::uint32_t>();
    const std::string topic = c["topic"];
    const json encoding = c.value("encoding", json());
    if (!isClientTopic(topic)) {
      std::string known;
      for (const auto& t : clientTopics()) known += (known.empty() ? "" : ", ") + std::string(t.name);
      status(kError, "advertise: '" + topic.substr(0, 128) + "' is not a client channel of this server (" + known + ")");
    } else if (encoding != "json") {
      status(kError, "advertise " + topic + ": encoding must be \"json\"");
    } else if (client_channels_.count(id)) {
      status(kError, "advertise " + topic + ": client channel id " + std::to_string(id) + " is in use");
    } else if (client_channels_.size() >= 64) {
      status(kError, "advertise " + topic + ": at most 64 client channels");
    } else {
      client_channels_[id] = topic;
    }
  }
}

void FoxgloveSession::clientUnadvertise(const json& m) {
  const auto it = m.find("channelIds");
  if (it == m.end() || !it->is_array()) return status(kError, "unadvertise: expected \"channelIds\": [id, ...]");
  for (const auto& id : *it)
    if (!isUint32(id) || client_channels_.erase(id.get<std::uint32_t>()) == 0)
      status(kWarning, "unadvertise: no client channel " + id.dump());
}

void FoxgloveSession::handleBinary(std::string_view data) {
  if (data.empty() || static_cast<std::uint8_t>(data[0]) != 0x01)
    return status(kError, "binary message: only client message data (opcode 0x01) is supported");
  if (data.size() < 5) return status(kError, "client message data: shorter than its 5-byte header");
  std::uint32_t channel = 0;
  for (int i = 0; i < 4; ++i) channel |= static_cast<std::uint32_t>(static_cast<std::uint8_t>(data[1 + i])) << (8 * i);
  const auto it = client_channels_.find(channel);
  if (it == client_channels_.end()) return status(kError, "client message data: channel " + std::to_string(channel) + " is not advertised");
  hub_.metrics().foxglove_client_messages.fetch_add(1, std::memory_order_relaxed);
  const std::string& topic = it->second;
  const json id = topic + "#" + std::to_string(++published_);
  std::string error;
  const auto command = nativeCommand(topic, data.substr(5), id, error);
  if (!command) {
    hub_.metrics().commands_rejected.fetch_add(1, std::memory_order_relaxed);
    return status(kError, topic + ": " + error);
  }
  auto parsed = protocol::parseCommand(*command);
  if (auto* e = std::get_if<protocol::ParseError>(&parsed)) {
    hub_.metrics().commands_rejected.fetch_add(1, std::memory_order_relaxed);
    return status(kError, topic + ": " + (e->type.empty() ? "" : e->type + " ") + "refused (" + e->code + "): " + e->message);
  }
  auto& message = std::get<protocol::Message>(parsed);
  if (std::holds_alternative<protocol::Subscribe>(message.command))
    return status(kError, topic + ": subscribe is the native protocol's; subscribe to Foxglove channels instead");
  message.received = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  if (!hub_.options().record.empty() && protocol::isRecorded(message.command))
    message.raw = std::make_shared<const std::string>(*command);  // --record keeps Foxglove input too
  const std::string type = message.type;
  if (!hub_.loop().submit(id_, std::move(message))) status(kError, topic + ": " + type + " refused (busy): the control loop's command queue is full");
}

// A reply of the control loop to one of our commands, or an event.
void FoxgloveSession::reply(const json& m) {
  const std::string type = m.value("type", "");
  if (type == "event") {
    const std::string kind = m.value("event", "");
    if (kind == "shutdown") status(kWarning, "the server is shutting down");
    if (subs_[static_cast<std::size_t>(Topic::Events)].active) {
      auto text = std::make_shared<const std::string>(Encoder::logMessage(m, unixNs()));
      push(Topic::Events, {std::move(text), unixNs()});
    }
    return;
  }
  const std::string command = m.value("command", "");
  const json id = m.value("id", json());
  const std::string from = id.is_string() ? id.get<std::string>().substr(0, id.get<std::string>().find('#')) : std::string("command");
  if (type == "error") {
    status(kError, from + ": " + command + " refused (" + m.value("code", "") + "): " + m.value("message", ""));
  } else if (type == "ack" && command != "heartbeat" && command != "set_targets") {
    json details = m;
    for (const char* k : {"type", "id", "command", "stack"}) details.erase(k);
    status(kInfo, from + ": " + command + " ok" + (details.empty() ? "" : " " + details.dump()));
  }
}

void FoxgloveSession::status(int level, const std::string& message) {
  sendText(json{{"op", "status"}, {"level", level}, {"message", message}}.dump(-1, ' ', false, json::error_handler_t::replace));
}

bool FoxgloveSession::wantsEvents() const {
  return (subscribed_.load(std::memory_order_relaxed) & (1u << static_cast<unsigned>(Topic::Events))) != 0;
}

void FoxgloveSession::offer(const server::SharedFrame& frame) {
  if ((subscribed_.load(std::memory_order_relaxed) & ~(1u << static_cast<unsigned>(Topic::Events))) == 0) return;
  net::dispatch(ws_.get_executor(), [self = shared_from_this(), frame] { self->takeFrame(*frame); });
}

// Strand only: each subscribed channel's message of the frame (a subscription made after the
// publisher encoded it has none in this frame and starts with the next).
void FoxgloveSession::takeFrame(const server::StreamFrame& frame) {
  if (!open_ || closing_ || frame.seq <= last_seq_) return;
  last_seq_ = frame.seq;
  for (std::size_t t = 0; t < kTopicCount; ++t)
    if (subs_[t].active && frame.foxglove[t]) push(static_cast<Topic>(t), {frame.foxglove[t], frame.foxglove_stamp_ns});
}

void FoxgloveSession::deliver(SharedText message) {
  net::post(ws_.get_executor(), [self = shared_from_this(), message = std::move(message)] {
    if (!self->open_ || self->closing_) return;
    const json m = json::parse(*message, nullptr, false);
    if (m.is_object()) self->reply(m);
  });
}

void FoxgloveSession::shutdown() {
  net::post(ws_.get_executor(), [self = shared_from_this()] {
    if (self->open_ && !self->closing_) {
      json ids = json::array();
      for (const auto& c : channels()) ids.push_back(channelId(c.topic));
      self->sendText(json{{"op", "unadvertise"}, {"channelIds", ids}}.dump());
    }
    self->close_requested_ = true;
    if (!self->writing_now_) self->startClose();
  });
}

// Strand only.
void FoxgloveSession::sendText(std::string text) {
  if (closing_) return;
  if (control_.size() >= hub_.options().max_queued_messages) return closeAsSlow();
  control_.push_back(std::make_shared<const std::string>(std::move(text)));
  doWrite();
}

void FoxgloveSession::push(Topic topic, Pending message) {
  auto& sub = subs_[static_cast<std::size_t>(topic)];
  if (!sub.active || closing_) return;
  if (sub.pending.size() >= channels()[static_cast<std::size_t>(topic)].depth) {
    sub.pending.pop_front();
    ++sub.dropped;
    hub_.metrics().foxglove_messages_dropped.fetch_add(1, std::memory_order_relaxed);
  }
  sub.pending.push_back(std::move(message));
  reportDrops();
  doWrite();
}

// At most every two seconds, one warning with the drops per channel since the last one.
void FoxgloveSession::reportDrops() {
  const auto now = std::chrono::steady_clock::now();
  if (now - drops_reported_ < std::chrono::seconds(2)) return;
  std::string list;
  std::uint64_t total = 0;
  for (std::size_t t = 0; t < kTopicCount; ++t) {
    auto& sub = subs_[t];
    if (sub.dropped == 0) continue;
    list += (list.empty() ? "" : ", ") + std::string(channels()[t].name) + ": " + std::to_string(sub.dropped);
    total += sub.dropped;
    sub.dropped = 0;
  }
  if (total == 0) return;
  const double seconds = std::chrono::duration<double>(now - drops_reported_).count();
  drops_reported_ = now;
  char span[32];
  std::snprintf(span, sizeof span, "%.1f", seconds);
  status(kWarning, "dropped " + std::to_string(total) + " messages in the last " + span +
                       " s, newer ones replaced them (the connection is slower than the stream): " + list);
}

void FoxgloveSession::doWrite() {
  if (writing_now_ || closing_) return;
  if (!control_.empty()) {
    writing_ = std::move(control_.front());
    control_.pop_front();
    writing_now_ = true;
    ws_.text(true);
    ws_.async_write(net::buffer(*writing_), beast::bind_front_handler(&FoxgloveSession::onWrite, shared_from_this(), false));
    return;
  }
  if (close_requested_) return startClose();
  for (std::size_t k = 0; k < kTopicCount; ++k) {
    const std::size_t t = (next_topic_ + k) % kTopicCount;
    auto& sub = subs_[t];
    if (sub.pending.empty()) continue;
    next_topic_ = t + 1;
    Pending p = std::move(sub.pending.front());
    sub.pending.pop_front();
    writing_ = std::move(p.payload);
    header_[0] = 0x01;  // message data
    putLE(header_.data() + 1, sub.id);
    putLE(header_.data() + 5, p.stamp_ns);
    writing_now_ = true;
    ws_.binary(true);
    const std::array<net::const_buffer, 2> buffers{net::buffer(header_), net::buffer(*writing_)};
    ws_.async_write(buffers, beast::bind_front_handler(&FoxgloveSession::onWrite, shared_from_this(), true));
    return;
  }
}

void FoxgloveSession::onWrite(bool channel_message, beast::error_code ec, std::size_t /*bytes*/) {
  writing_.reset();
  writing_now_ = false;
  if (ec) {
    closing_ = true;
    return;
  }
  (channel_message ? hub_.metrics().foxglove_messages_sent : hub_.metrics().messages_sent).fetch_add(1, std::memory_order_relaxed);
  doWrite();
}

void FoxgloveSession::closeAsSlow() {
  // Status messages may not be dropped: a client that does not read them goes, as in the native
  // protocol. A close frame could not get through a full socket either: close the TCP connection.
  hub_.metrics().clients_closed_slow.fetch_add(1, std::memory_order_relaxed);
  closing_ = true;
  control_.clear();
  for (auto& s : subs_) s.pending.clear();
  beast::error_code ignored;
  beast::get_lowest_layer(ws_).socket().shutdown(tcp::socket::shutdown_both, ignored);
  beast::get_lowest_layer(ws_).socket().close(ignored);
}

void FoxgloveSession::startClose() {
  if (closing_) return;
  closing_ = true;
  ws_.async_close(websocket::close_reason(websocket::close_code::going_away, "server shutting down"),
                  [self = shared_from_this()](beast::error_code) {});
}

}  // namespace capstack::foxglove
