#pragma once
// One HTTP connection: answers GET requests (dashboard files, /api/*, /healthz, /metrics) and
// camera image posts (POST /api/cameras/<camera>/image), and hands a WebSocket upgrade on /ws,
// after checking the Origin, to a FoxgloveSession when the client asks for a Foxglove
// subprotocol, else to a (native) WebSocketSession. On a TLS connection it first tells a TLS
// client from a plain HTTP one (refused with a 400 naming the https:// URL) and does the handshake.

#include "net/hub.hpp"
#include "net/server_stream.hpp"

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <memory>
#include <optional>

namespace capstack::server {

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(ServerStream&& stream, Hub& hub);
  void run();

 private:
  void onDetect(boost::beast::error_code ec, bool tls);
  void onHandshake(boost::beast::error_code ec, std::size_t used);
  void doRead();
  void onHeader(boost::beast::error_code ec, std::size_t bytes);
  void onRead(boost::beast::error_code ec, std::size_t bytes);
  void onWrite(bool close, boost::beast::error_code ec, std::size_t bytes);
  void doClose();
  template <class Body>
  void send(boost::beast::http::response<Body>&& res);
  void handle(boost::beast::http::request<boost::beast::http::string_body>& req);
  // /api/cameras[/<camera>/image]: POST an image, GET the last one (docs/protocol.md).
  void handleCamera(boost::beast::http::request<boost::beast::http::string_body>& req, std::string_view path);
  // /api/meshes/<id>: the robot's mesh files (docs/protocol.md, "Meshes").
  void handleMesh(boost::beast::http::request<boost::beast::http::string_body>& req, std::string_view path);
  // A file as the response (HEAD: its headers); false when it cannot be opened.
  bool sendFile(const boost::beast::http::request<boost::beast::http::string_body>& req, const std::string& file,
                std::string_view content_type);
  bool originAllowed(const boost::beast::http::request<boost::beast::http::string_body>& req) const;

  ServerStream stream_;
  boost::beast::flat_buffer buffer_;
  Hub& hub_;
  std::optional<boost::beast::http::request_parser<boost::beast::http::string_body>> parser_;
  std::shared_ptr<void> response_;
};

}  // namespace capstack::server
