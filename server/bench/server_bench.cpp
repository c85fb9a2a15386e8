// capstack-server-bench: N WebSocket clients on loopback subscribed at the stream rate. For each
// phase (idle, 1 client, N clients, N clients + 1 stalled client) it reports the latency from a
// state frame's tick (its "stamp") to receipt (p50, p99), the control loop's wake-up jitter p99
// (from /metrics histogram deltas) and the server's CPU use (/proc/PID/stat).
//   capstack-server-bench --port P --pid PID [--clients 32] [--seconds 10]
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>
#include <unistd.h>

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;

namespace {

double unixNow() { return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count(); }

std::string get(const std::string& port, const std::string& target) {
  net::io_context ioc;
  tcp::resolver resolver(ioc);
  beast::tcp_stream stream(ioc);
  stream.connect(resolver.resolve("127.0.0.1", port));
  http::request<http::empty_body> req{http::verb::get, target, 11};
  req.set(http::field::host, "127.0.0.1");
  http::write(stream, req);
  beast::flat_buffer buffer;
  http::response<http::string_body> res;
  http::read(stream, buffer, res);
  return res.body();
}

std::map<double, double> histogram(const std::string& metrics, const std::string& name) {
  std::map<double, double> buckets;
  std::istringstream in(metrics);
  std::string line;
  const std::string prefix = name + "_bucket{le=\"";
  while (std::getline(in, line)) {
    if (line.rfind(prefix, 0) != 0) continue;
    const auto end = line.find('"', prefix.size());
    const std::string le = line.substr(prefix.size(), end - prefix.size());
    buckets[le == "+Inf" ? 1e9 : std::stod(le)] = std::stod(line.substr(line.rfind(' ') + 1));
  }
  return buckets;
}

double quantileDelta(const std::map<double, double>& a, const std::map<double, double>& b, double q) {
  const double total = b.rbegin()->second - a.rbegin()->second;
  if (total <= 0) return 0;
  double prev_le = 0, prev = 0;
  for (const auto& [le, count] : b) {
    const double c = count - a.at(le);
    if (c >= q * total) {
      const double frac = (q * total - prev) / std::max(c - prev, 1e-9);
      return prev_le + (std::min(le, 0.1) - prev_le) * frac;  // linear within the bucket
    }
    prev_le = le;
    prev = c;
  }
  return prev_le;
}

double cpuSeconds(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string s((std::istreambuf_iterator<char>(in)), {});
  std::istringstream fields(s.substr(s.rfind(')') + 2));
  std::string f;
  double utime = 0, stime = 0;
  for (int i = 3; i <= 15 && fields >> f; ++i) {
    if (i == 14) utime = std::stod(f);
    if (i == 15) stime = std::stod(f);
  }
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

struct Client : std::enable_shared_from_this<Client> {
  explicit Client(net::io_context& ioc) : ws(ioc) {}
  websocket::stream<beast::tcp_stream> ws;
  beast::flat_buffer buffer;
  std::vector<double>* latencies = nullptr;
  bool recording = false;

  void start(const std::string& port) {
    tcp::resolver resolver(ws.get_executor());
    beast::get_lowest_layer(ws).connect(resolver.resolve("127.0.0.1", port));
    beast::get_lowest_layer(ws).socket().set_option(tcp::no_delay(true));
    ws.handshake("127.0.0.1", "/ws");
    read();
  }
  void read() {
    ws.async_read(buffer, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return;
      const double now = unixNow();
      const auto data = self->buffer.cdata();
      const std::string_view text(static_cast<const char*>(data.data()), std::min<std::size_t>(data.size(), 200));
      const auto at = text.find("\"stamp\":");
      if (self->recording && at != std::string_view::npos && text.find("\"type\":\"state\"") != std::string_view::npos)
        self->latencies->push_back(now - std::strtod(std::string(text.substr(at + 8, 24)).c_str(), nullptr));
      self->buffer.consume(self->buffer.size());
      self->read();
    });
  }
};

struct Result {
  std::string name;
  double p50 = 0, p99 = 0, jitter_p50 = 0, jitter_p99 = 0, cpu = 0, frames = 0, dropped = 0;
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

double counter(const std::string& metrics, const std::string& name) {
  const auto at = metrics.find("\n" + name + " ");
  return at == std::string::npos ? 0 : std::stod(metrics.substr(at + name.size() + 2));
}

}  // namespace

int main(int argc, char** argv) {
  std::string port;
  int pid = 0, clients = 32;
  double seconds = 10;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--port") port = argv[i + 1];
    else if (a == "--pid") pid = std::atoi(argv[i + 1]);
    else if (a == "--clients") clients = std::atoi(argv[i + 1]);
    else if (a == "--seconds") seconds = std::atof(argv[i + 1]);
  }
  if (port.empty() || pid <= 0) {
    std::fprintf(stderr, "usage: %s --port P --pid SERVER_PID [--clients 32] [--seconds 10]\n", argv[0]);
    return 2;
  }
  net::io_context ioc;
  auto work = net::make_work_guard(ioc);
  std::thread io([&] { ioc.run(); });
  std::vector<std::shared_ptr<Client>> all;
  std::vector<double> latencies;
  std::vector<Result> results;
  std::unique_ptr<tcp::socket> stalled;

  auto phase = [&](const std::string& name, int n, bool with_stalled) {
    while (static_cast<int>(all.size()) < n) {
      auto c = std::make_shared<Client>(ioc);
      c->latencies = &latencies;
      c->start(port);
      all.push_back(c);
    }
    if (with_stalled && !stalled) {
      stalled = std::make_unique<tcp::socket>(ioc);
      stalled->open(tcp::v4());
      stalled->set_option(net::socket_base::receive_buffer_size(2048));
      stalled->connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), static_cast<unsigned short>(std::stoi(port))));
      const std::string upgrade =
          "GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
          "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";
      net::write(*stalled, net::buffer(upgrade));
      std::this_thread::sleep_for(std::chrono::seconds(2));  // let its socket buffers fill
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    net::post(ioc, [&] {
      latencies.clear();
      for (auto& c : all) c->recording = true;
    });
    const std::string m0 = get(port, "/metrics");
    const double cpu0 = cpuSeconds(pid);
    const auto t0 = std::chrono::steady_clock::now();
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    const double cpu1 = cpuSeconds(pid);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string m1 = get(port, "/metrics");
    std::vector<double> copy;
    net::post(ioc, [&] {
      for (auto& c : all) c->recording = false;
      copy = latencies;
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    Result r;
    r.name = name;
    r.p50 = percentile(copy, 0.5);
    r.p99 = percentile(copy, 0.99);
    const auto h0 = histogram(m0, "capstack_loop_jitter_seconds"), h1 = histogram(m1, "capstack_loop_jitter_seconds");
    r.jitter_p50 = quantileDelta(h0, h1, 0.5);
    r.jitter_p99 = quantileDelta(h0, h1, 0.99);
    r.cpu = 100.0 * (cpu1 - cpu0) / wall;
    r.frames = static_cast<double>(copy.size());
    r.dropped = counter(m1, "capstack_state_frames_dropped_total") - counter(m0, "capstack_state_frames_dropped_total");
    results.push_back(r);
    std::printf("%-26s latency p50 %7.3f ms  p99 %7.3f ms | loop jitter p50 %6.1f us  p99 %6.1f us | server CPU %5.1f %% | %6.0f frames received, %4.0f dropped\n",
                r.name.c_str(), r.p50 * 1e3, r.p99 * 1e3, r.jitter_p50 * 1e6, r.jitter_p99 * 1e6, r.cpu, r.frames, r.dropped);
    std::fflush(stdout);
  };
  phase("idle (no clients)", 0, false);
  phase("1 client", 1, false);
  phase(std::to_string(clients) + " clients", clients, false);
  phase(std::to_string(clients) + " clients + 1 stalled", clients, true);
  work.reset();
  ioc.stop();
  io.join();
  return 0;
}
