#pragma once
// Accepts TCP connections and starts an HttpSession on its own strand for each: over TLS when
// given a TLS context (HTTPS/WSS only on that port), else plain HTTP/WS.

#include "net/hub.hpp"

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl/context.hpp>

#include <memory>

namespace capstack::server {

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  // Throws boost::system::system_error when the address cannot be bound.
  Listener(boost::asio::io_context& ioc, const boost::asio::ip::tcp::endpoint& endpoint, Hub& hub,
           std::shared_ptr<boost::asio::ssl::context> tls = nullptr);
  void run();
  void stop();  // thread-safe
  boost::asio::ip::tcp::endpoint endpoint() const { return acceptor_.local_endpoint(); }

 private:
  void doAccept();
  void onAccept(boost::system::error_code ec, boost::asio::ip::tcp::socket socket);

  boost::asio::io_context& ioc_;
  boost::asio::ip::tcp::acceptor acceptor_;
  Hub& hub_;
  std::shared_ptr<boost::asio::ssl::context> tls_;
};

}  // namespace capstack::server
