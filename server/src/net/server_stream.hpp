#pragma once
// The byte stream of one connection: TCP, or TLS over TCP when the server runs with a certificate
// (docs/server.md, "HTTPS"). The choice is made per connection at run time, so the HTTP session and
// both WebSocket sessions (native and Foxglove) are one code for plain and TLS connections.
// It models Beast's AsyncStream (handlers, not arbitrary completion tokens) and the websocket
// teardown customisation; get_lowest_layer() reaches the tcp_stream either way.

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl/context.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <boost/beast/ssl/ssl_stream.hpp>
#include <boost/beast/websocket/teardown.hpp>

#include <optional>
#include <utility>

namespace capstack::server {

class ServerStream {
 public:
  using tls_stream_type = boost::beast::ssl_stream<boost::beast::tcp_stream>;
  using next_layer_type = boost::beast::tcp_stream;
  using executor_type = next_layer_type::executor_type;

  explicit ServerStream(boost::asio::ip::tcp::socket&& socket) : plain_(std::in_place, std::move(socket)) {}
  ServerStream(boost::asio::ip::tcp::socket&& socket, boost::asio::ssl::context& tls) : tls_(std::in_place, std::move(socket), tls) {}

  bool tls() const { return tls_.has_value(); }
  tls_stream_type& tlsStream() { return *tls_; }  // tls() only
  next_layer_type& next_layer() noexcept { return tls_ ? tls_->next_layer() : *plain_; }
  const next_layer_type& next_layer() const noexcept { return tls_ ? tls_->next_layer() : *plain_; }
  executor_type get_executor() noexcept { return next_layer().get_executor(); }

  template <class MutableBuffers, class Handler>
  void async_read_some(const MutableBuffers& buffers, Handler&& handler) {
    if (tls_) tls_->async_read_some(buffers, std::forward<Handler>(handler));
    else plain_->async_read_some(buffers, std::forward<Handler>(handler));
  }
  template <class ConstBuffers, class Handler>
  void async_write_some(const ConstBuffers& buffers, Handler&& handler) {
    if (tls_) tls_->async_write_some(buffers, std::forward<Handler>(handler));
    else plain_->async_write_some(buffers, std::forward<Handler>(handler));
  }

  // Websocket close: the TLS close_notify, then the TCP teardown (Beast's own overloads).
  friend void teardown(boost::beast::role_type role, ServerStream& s, boost::beast::error_code& ec) {
    using boost::beast::websocket::teardown;
    if (s.tls_) teardown(role, *s.tls_, ec);
    else teardown(role, *s.plain_, ec);
  }
  template <class Handler>
  friend void async_teardown(boost::beast::role_type role, ServerStream& s, Handler&& handler) {
    using boost::beast::websocket::async_teardown;
    if (s.tls_) async_teardown(role, *s.tls_, std::forward<Handler>(handler));
    else async_teardown(role, *s.plain_, std::forward<Handler>(handler));
  }

 private:
  std::optional<next_layer_type> plain_;
  std::optional<tls_stream_type> tls_;
};

}  // namespace capstack::server
