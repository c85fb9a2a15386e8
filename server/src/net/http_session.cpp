#include "net/http_session.hpp"

#include "foxglove/session.hpp"
#include "net/driver_session.hpp"
#include "net/static_files.hpp"
#include "perception/marker_worker.hpp"
#include "net/websocket_session.hpp"

#include <boost/asio/dispatch.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core/detect_ssl.hpp>
#include <boost/beast/websocket.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <optional>

namespace capstack::server {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;
using Request = http::request<http::string_body>;

namespace {

constexpr std::uint64_t kBodyLimit = 64 * 1024;  // any request but a camera image post

constexpr std::string_view kFallbackIndex = R"(<!doctype html>
<html><head><meta charset="utf-8"><title>capstack</title></head>
<body><h1>capstack-server</h1>
<p>The dashboard is not built into the web root. Endpoints: <a href="/api/model">/api/model</a>,
<a href="/api/state">/api/state</a>, <a href="/healthz">/healthz</a>, <a href="/metrics">/metrics</a>,
WebSocket <code>/ws</code> (docs/protocol.md).</p></body></html>
)";

http::response<http::string_body> textResponse(const Request& req, http::status status, std::string_view type, std::string body) {
  http::response<http::string_body> res{status, req.version()};
  res.set(http::field::server, "capstack-server");
  res.set(http::field::content_type, type);
  res.set(http::field::cache_control, "no-store");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(body);
  res.prepare_payload();
  if (req.method() == http::verb::head) res.body().clear();  // Content-Length stays that of GET
  return res;
}

std::string_view pathOf(std::string_view target) {
  const auto q = target.find('?');
  return q == std::string_view::npos ? target : target.substr(0, q);
}

}  // namespace

HttpSession::HttpSession(ServerStream&& stream, Hub& hub) : stream_(std::move(stream)), hub_(hub) {}

void HttpSession::run() {
  if (!stream_.tls())
    return net::dispatch(stream_.get_executor(), beast::bind_front_handler(&HttpSession::doRead, shared_from_this()));
  beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(30));
  beast::async_detect_ssl(stream_.next_layer(), buffer_, beast::bind_front_handler(&HttpSession::onDetect, shared_from_this()));
}

// A plain HTTP request on the TLS port gets a plain answer naming the https:// URL, then the
// connection closes; anything else that is not TLS is just closed.
void HttpSession::onDetect(beast::error_code ec, bool tls) {
  if (ec) return;
  if (tls) {
    stream_.tlsStream().async_handshake(net::ssl::stream_base::server, buffer_.data(),
                                        beast::bind_front_handler(&HttpSession::onHandshake, shared_from_this()));
    return;
  }
  static constexpr std::string_view kRefusal =
      "HTTP/1.1 400 Bad Request\r\nServer: capstack-server\r\nContent-Type: text/plain\r\nContent-Length: 58\r\n"
      "Connection: close\r\n\r\nthis port serves HTTPS only: use https:// and wss:// URLs\n";
  net::async_write(stream_.next_layer(), net::buffer(kRefusal.data(), kRefusal.size()),
                   [self = shared_from_this()](beast::error_code, std::size_t) {
                     beast::error_code ignored;
                     self->stream_.next_layer().socket().shutdown(tcp::socket::shutdown_both, ignored);
                   });
}

void HttpSession::onHandshake(beast::error_code ec, std::size_t used) {
  if (ec) return;  // not TLS after all, an unknown CA to the client, or a timeout: the connection closes
  buffer_.consume(used);
  doRead();
}

void HttpSession::doRead() {
  parser_.emplace();
  // Beast checks Content-Length against the limit while parsing the header: allow an image here
  // and narrow it down in onHeader for everything that is not an image post.
  parser_->body_limit(std::max<std::uint64_t>(kBodyLimit, hub_.options().max_image_bytes));
  parser_->header_limit(16 * 1024);
  beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(30));
  // The header first: a camera image post may have a larger body than other requests.
  http::async_read_header(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpSession::onHeader, shared_from_this()));
}

void HttpSession::onHeader(beast::error_code ec, std::size_t bytes) {
  if (ec) return onRead(ec, bytes);
  const auto& req = parser_->get();
  if (req.method() != http::verb::post || pathOf(req.target()).rfind("/api/cameras/", 0) != 0) {
    if (const auto length = parser_->content_length(); length && *length > kBodyLimit) return onRead(http::error::body_limit, bytes);
    parser_->body_limit(kBodyLimit);
  }
  http::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpSession::onRead, shared_from_this()));
}

bool HttpSession::originAllowed(const Request& req) const {
  const auto origin = req[http::field::origin];
  if (origin.empty()) return true;  // not a browser
  const auto host = req[http::field::host];
  if (!host.empty() && (origin == "http://" + std::string(host) || origin == "https://" + std::string(host))) return true;
  for (const auto& allowed : hub_.options().allow_origins)
    if (allowed == "*" || allowed == origin) return true;
  return false;
}

void HttpSession::onRead(beast::error_code ec, std::size_t /*bytes*/) {
  if (ec == http::error::end_of_stream) return doClose();
  if (ec) {
    if (ec == http::error::body_limit || ec == http::error::header_limit) {
      // The oversized request was never read: answer as HTTP/1.1 and close the connection.
      Request unread;
      unread.version(11);
      unread.keep_alive(false);
      return send(textResponse(unread, http::status::payload_too_large, "text/plain", "request too large\n"));
    }
    return;
  }
  Request& req = parser_->get();
  if (websocket::is_upgrade(req)) {
    if (pathOf(req.target()) != "/ws")
      return send(textResponse(req, http::status::not_found, "text/plain", "WebSocket endpoint is /ws\n"));
    if (!originAllowed(req))
      return send(textResponse(req, http::status::forbidden, "text/plain", "origin not allowed\n"));
    if (hub_.shuttingDown())
      return send(textResponse(req, http::status::service_unavailable, "text/plain", "shutting down\n"));
    beast::get_lowest_layer(stream_).expires_never();
    // The subprotocol chooses the protocol: the robot driver's or Foxglove's when offered, else the native one.
    if (offersDriverSubprotocol(req[http::field::sec_websocket_protocol])) {
      std::make_shared<DriverSession>(std::move(stream_), hub_, hub_.driver())->run(parser_->release());
      return;
    }
    if (auto subprotocol = foxglove::chooseSubprotocol(req[http::field::sec_websocket_protocol])) {
      std::make_shared<foxglove::FoxgloveSession>(std::move(stream_), hub_, std::move(*subprotocol))->run(parser_->release());
      return;
    }
    std::make_shared<WebSocketSession>(std::move(stream_), hub_)->run(parser_->release());
    return;
  }
  handle(req);
}

void HttpSession::handle(Request& req) {
  if (const std::string_view p = pathOf(req.target()); p == "/api/cameras" || p.rfind("/api/cameras/", 0) == 0)
    return handleCamera(req, p);
  if (req.method() != http::verb::get && req.method() != http::verb::head) {
    auto res = textResponse(req, http::status::method_not_allowed, "text/plain", "only GET and HEAD\n");
    res.set(http::field::allow, "GET, HEAD");
    return send(std::move(res));
  }
  const std::string_view path = pathOf(req.target());
  if (path == "/healthz") {
    const bool ok = hub_.loop().running();
    return send(textResponse(req, ok ? http::status::ok : http::status::service_unavailable, "application/json",
                             std::string(R"({"status":")") + (ok ? "ok" : "stopped") + R"(","tick":)" +
                                 std::to_string(hub_.loop().ticks()) + R"(,"clients":)" +
                                 std::to_string(hub_.sessionCount()) + "}\n"));
  }
  if (path == "/metrics")
    return send(textResponse(req, http::status::ok, "text/plain; version=0.0.4; charset=utf-8", hub_.metrics().render()));
  if (path == "/api/model") {
    const auto doc = hub_.loop().modelDocument();
    return send(textResponse(req, http::status::ok, "application/json", doc ? *doc : "{}"));
  }
  if (path == "/api/state") {
    const auto state = hub_.latestState();
    if (!state) return send(textResponse(req, http::status::service_unavailable, "application/json", R"({"error":"no state yet"})"));
    return send(textResponse(req, http::status::ok, "application/json", *state));
  }
  if (path == "/api/meshes" || path.rfind("/api/meshes/", 0) == 0) return handleMesh(req, path);
  if (path.rfind("/api/", 0) == 0 || path == "/ws")
    return send(textResponse(req, http::status::not_found, "text/plain", "not found\n"));

  const auto file = resolveStaticPath(hub_.options().web_root, req.target());
  if (!file) {
    if (path == "/" || path == "/index.html") return send(textResponse(req, http::status::ok, "text/html; charset=utf-8", std::string(kFallbackIndex)));
    return send(textResponse(req, http::status::not_found, "text/plain", "not found\n"));
  }
  if (!sendFile(req, *file, mimeType(*file))) send(textResponse(req, http::status::not_found, "text/plain", "not found\n"));
}

// /api/meshes/<id>: a mesh file /api/model names, by the id in its "url" (docs/protocol.md, "Meshes").
void HttpSession::handleMesh(Request& req, std::string_view path) {
  auto fail = [&](std::string message) {
    const nlohmann::json body{{"error", "unknown_mesh"}, {"message", std::move(message)}};
    return send(textResponse(req, http::status::not_found, "application/json", body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n"));
  };
  const std::string_view prefix = "/api/meshes/";
  const auto& geometry = hub_.loop().geometry();
  if (path.size() <= prefix.size())
    return fail("mesh files are /api/meshes/<id>, with the ids of /api/model's \"url\" fields (" +
                std::to_string(geometry.meshCount()) + " meshes)");
  const std::string_view id = path.substr(prefix.size());
  const RobotGeometry::MeshFile* mesh = geometry.find(id);
  if (mesh == nullptr)
    return fail("no mesh '" + std::string(id.substr(0, 64)) + "': " + std::to_string(geometry.meshCount()) +
                " meshes, ids as /api/model's \"url\" fields name them");
  if (!sendFile(req, mesh->path, meshContentType(mesh->format))) fail("mesh " + std::string(id) + ": the file can no longer be read");
}

bool HttpSession::sendFile(const Request& req, const std::string& file, std::string_view content_type) {
  http::file_body::value_type body;
  beast::error_code ec;
  body.open(file.c_str(), beast::file_mode::scan, ec);
  if (ec) return false;
  const auto size = body.size();
  if (req.method() == http::verb::head) {
    http::response<http::empty_body> res{http::status::ok, req.version()};
    res.set(http::field::server, "capstack-server");
    res.set(http::field::content_type, content_type);
    res.content_length(size);
    res.keep_alive(req.keep_alive());
    send(std::move(res));
    return true;
  }
  http::response<http::file_body> res{std::piecewise_construct, std::make_tuple(std::move(body)),
                                      std::make_tuple(http::status::ok, req.version())};
  res.set(http::field::server, "capstack-server");
  res.set(http::field::content_type, content_type);
  res.content_length(size);
  res.keep_alive(req.keep_alive());
  send(std::move(res));
  return true;
}

void HttpSession::handleCamera(Request& req, std::string_view path) {
  using nlohmann::json;
  auto answer = [&](http::status status, const json& body) {
    return send(textResponse(req, status, "application/json", body.dump(-1, ' ', false, json::error_handler_t::replace) + "\n"));
  };
  auto fail = [&](http::status status, const std::string& code, const std::string& message) {
    if (req.method() == http::verb::post) hub_.metrics().commands_rejected.fetch_add(1, std::memory_order_relaxed);
    return answer(status, {{"error", code}, {"message", message}});
  };
  MarkerWorker* markers = hub_.markers();
  if (path == "/api/cameras") {
    if (req.method() != http::verb::get && req.method() != http::verb::head)
      return fail(http::status::method_not_allowed, "method_not_allowed", "GET /api/cameras");
    json cams = json::array();
    if (markers)
      for (const auto& c : markers->config().cameras)
        cams.push_back({{"name", c.name}, {"width", c.width}, {"height", c.height},
                        {"intrinsics", {{"fx", c.K.fx}, {"fy", c.K.fy}, {"cx", c.K.cx}, {"cy", c.K.cy}}},
                        {"distortion", c.distortion}, {"link", c.link.empty() ? json(nullptr) : json(c.link)}});
    return answer(http::status::ok, {{"cameras", cams}});
  }
  // /api/cameras/<camera>/image
  std::string_view rest = path.substr(std::string_view("/api/cameras/").size());
  const auto slash = rest.find('/');
  if (slash == std::string_view::npos || slash == 0 || rest.substr(slash) != "/image")
    return fail(http::status::not_found, "not_found", "camera endpoints: /api/cameras, /api/cameras/<camera>/image");
  const std::string camera(rest.substr(0, slash));
  if (!markers) return fail(http::status::not_found, "not_supported", "the scenario has no cameras (perception.cameras)");
  if (req.method() == http::verb::get || req.method() == http::verb::head) {
    const auto image = markers->latestImage(camera);
    if (!image) return fail(http::status::not_found, "no_image", "no image from camera '" + camera + "' yet");
    http::response<http::string_body> res{http::status::ok, req.version()};
    res.set(http::field::server, "capstack-server");
    res.set(http::field::content_type, image->content_type);
    res.set(http::field::cache_control, "no-store");
    res.set("X-Frame", std::to_string(image->seq));
    res.keep_alive(req.keep_alive());
    res.body() = *image->bytes;
    res.prepare_payload();
    if (req.method() == http::verb::head) res.body().clear();
    return send(std::move(res));
  }
  if (req.method() != http::verb::post)
    return fail(http::status::method_not_allowed, "method_not_allowed", "GET or POST /api/cameras/<camera>/image");
  if (!originAllowed(req)) return fail(http::status::forbidden, "origin_not_allowed", "origin not allowed");
  if (const std::string& token = hub_.options().token; !token.empty()) {
    const auto auth = req[http::field::authorization];
    if (auth != "Bearer " + token) return fail(http::status::unauthorized, "bad_token", "Authorization: Bearer <operator token> required");
  }
  const auto type = req[http::field::content_type];
  if (!type.empty() && type.rfind("image/png", 0) != 0 && type.rfind("image/jpeg", 0) != 0 &&
      type.rfind("application/octet-stream", 0) != 0)
    return fail(http::status::unsupported_media_type, "invalid_image", "Content-Type must be image/png or image/jpeg");
  std::optional<double> stamp;
  if (const auto t = req["X-Capture-Time"]; !t.empty()) {
    char* end = nullptr;
    const std::string text(t);
    const double v = std::strtod(text.c_str(), &end);
    if (end != text.c_str() + text.size() || !std::isfinite(v) || v < 0.0)
      return fail(http::status::bad_request, "invalid_field", "X-Capture-Time: expected Unix seconds");
    stamp = v;
  }
  auto bytes = std::make_shared<const std::string>(std::move(req.body()));
  const std::size_t size = bytes->size();
  std::string message;
  if (const std::string code = markers->offerEncoded(camera, std::move(bytes), stamp, message); !code.empty())
    return fail(code == "unknown_camera" ? http::status::not_found : http::status::bad_request, code, message);
  hub_.metrics().commands_accepted.fetch_add(1, std::memory_order_relaxed);
  return answer(http::status::accepted, {{"camera", camera}, {"bytes", size}});
}

template <class Body>
void HttpSession::send(http::response<Body>&& res) {
  auto sp = std::make_shared<http::response<Body>>(std::move(res));
  response_ = sp;
  http::async_write(stream_, *sp, beast::bind_front_handler(&HttpSession::onWrite, shared_from_this(), sp->need_eof()));
}

void HttpSession::onWrite(bool close, beast::error_code ec, std::size_t /*bytes*/) {
  response_.reset();
  if (ec) return;
  if (close || hub_.shuttingDown()) return doClose();
  doRead();
}

void HttpSession::doClose() {
  if (stream_.tls()) {
    stream_.tlsStream().async_shutdown([self = shared_from_this()](beast::error_code) {
      beast::error_code ignored;
      self->stream_.next_layer().socket().shutdown(tcp::socket::shutdown_both, ignored);
    });
    return;
  }
  beast::error_code ec;
  stream_.next_layer().socket().shutdown(tcp::socket::shutdown_send, ec);
}

}  // namespace capstack::server
