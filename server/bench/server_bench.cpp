// capstack-server-bench: N WebSocket clients on loopback subscribed at the stream rate. One
// 1-client phase, then R interleaved rounds of three phases — idle (no client), N clients, N
// clients + 1 stalled client (a new one each round) — so that the machine's slow drifts fall on
// every kind of phase alike. For each phase it reports the latency from a state frame's tick (its
// "stamp") to receipt (p50, p99), the control loop's wake-up jitter (p50, p99, from /metrics
// histogram deltas) with the loop's run-queue wait and spin gaps, the server's CPU use
// (/proc/PID/stat) and the machine's load; then every kind of phase pooled over all rounds with a
// verdict on the goals, and round by round how often both goals held and whether the stalled
// client's phase was the worse one.
//   capstack-server-bench --port P --pid PID [--clients 32] [--seconds 5] [--rounds 4]
//
// The clients are one thread and one epoll set of non-blocking sockets with a minimal WebSocket
// reader (server frames are unmasked): the receipt time is taken right after the bytes that
// complete a frame are read, before anything is parsed, and only the stamp at the frame's start is
// parsed. "kernel" latency is the stamp → the kernel's receive timestamp (SO_TIMESTAMPNS) of the
// read that completed the frame: the same path without the bench client's own scheduling delay.
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/epoll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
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

// The q-quantile of the observations between two scrapes of a cumulative histogram, linear
// within a bucket (the +Inf bucket reports its lower bound).
double quantileDelta(const std::map<double, double>& a, const std::map<double, double>& b, double q) {
  if (a.empty() || b.empty()) return 0;
  const double total = b.rbegin()->second - a.rbegin()->second;
  if (total <= 0) return 0;
  double prev_le = 0, prev = 0;
  for (const auto& [le, count] : b) {
    const double c = count - a.at(le);
    if (c >= q * total) {
      if (le >= 1e9) return prev_le;
      const double frac = (q * total - prev) / std::max(c - prev, 1e-9);
      return prev_le + (le - prev_le) * frac;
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

double selfCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// Machine-wide: every CPU's steal time (the hypervisor ran something else) and the time all
// CPUs spent idle, in seconds, from /proc/stat's "cpu" line.
struct CpuTimes {
  double steal = 0, idle = 0;
};
CpuTimes cpuTimes() {
  std::ifstream in("/proc/stat");
  std::string cpu;
  double v[10] = {};
  in >> cpu;
  for (double& x : v) in >> x;
  const double hz = static_cast<double>(sysconf(_SC_CLK_TCK));
  return {v[7] / hz, (v[3] + v[4]) / hz};
}

// The server's threads by name (capstack-loop, capstack-pub, capstack-io; the main thread keeps
// the process's name): CPU time, time spent runnable but waiting for a CPU (schedstat), and
// involuntary context switches, summed per name.
struct ThreadStats {
  double cpu = 0, wait = 0, preempted = 0;
};
std::map<std::string, ThreadStats> threadStats(int pid) {
  std::map<std::string, ThreadStats> out;
  std::error_code ec;
  for (const auto& task : std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
    std::ifstream comm(task.path() / "comm"), sched(task.path() / "schedstat"), status(task.path() / "status");
    std::string name, line;
    std::getline(comm, name);
    double run_ns = 0, wait_ns = 0;
    sched >> run_ns >> wait_ns;
    double preempted = 0;
    while (std::getline(status, line))
      if (line.rfind("nonvoluntary_ctxt_switches:", 0) == 0) preempted = std::stod(line.substr(27));
    auto& s = out[name];
    s.cpu += run_ns * 1e-9;
    s.wait += wait_ns * 1e-9;
    s.preempted += preempted;
  }
  return out;
}

std::string threadReport(const std::map<std::string, ThreadStats>& a, const std::map<std::string, ThreadStats>& b, double wall) {
  std::string out;
  for (const auto& [name, s1] : b) {
    const auto it = a.find(name);
    const ThreadStats s0 = it == a.end() ? ThreadStats{} : it->second;
    char part[160];
    std::snprintf(part, sizeof part, "%s%s CPU %.1f %% waited %.0f us/s preempted %.0f/s", out.empty() ? "" : "; ", name.c_str(),
                  100 * (s1.cpu - s0.cpu) / wall, 1e6 * (s1.wait - s0.wait) / wall, (s1.preempted - s0.preempted) / wall);
    out += part;
  }
  return out;
}

double loadAverage() {
  std::ifstream in("/proc/loadavg");
  double l = 0;
  in >> l;
  return l;
}

int connectTo(int port, int rcvbuf) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw std::runtime_error("socket");
  if (rcvbuf > 0) setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  const int one = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) throw std::runtime_error("connect");
  return fd;
}

void sendAll(int fd, const std::string& s) {
  std::size_t off = 0;
  while (off < s.size()) {
    const ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n <= 0) throw std::runtime_error("send");
    off += static_cast<std::size_t>(n);
  }
}

const std::string kUpgrade =
    "GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";

// One WebSocket client: blocking handshake, then non-blocking reads driven by the epoll loop.
struct Client {
  int fd = -1;
  std::vector<char> buf;  // unread bytes
  std::size_t len = 0;
  double stamp = 0;  // of the state message whose fragments are arriving (0: none)
  std::uint64_t seq = 0, last_seq = 0;  // its "seq"; the last complete one's (0: none yet)

  explicit Client(int port) : buf(1 << 20) {
    fd = connectTo(port, 0);
    const int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one);
    sendAll(fd, kUpgrade);
    std::string head;
    char c;
    while (head.size() < 4 || head.compare(head.size() - 4, 4, "\r\n\r\n") != 0) {  // byte-wise: no frame bytes swallowed
      if (::recv(fd, &c, 1, 0) != 1) throw std::runtime_error("handshake");
      head.push_back(c);
    }
    if (head.rfind("HTTP/1.1 101", 0) != 0) throw std::runtime_error("handshake refused: " + head);
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL, 0) | O_NONBLOCK);
  }
};

struct Samples {
  std::vector<double> receipt, kernel;
  std::uint64_t reads = 0, wakeups = 0;  // recvmsg calls that returned data, epoll_wait returns with events
  std::uint64_t lost = 0;  // state frames missing between two a client received (their seq)
};

// Reads every client until stopped; records frames while `recording`. Clients come and go
// between phases (set): the epoll set carries client ids, looked up under the lock, so an event
// of a client closed meanwhile is skipped.
class Reader {
 public:
  explicit Reader(int port) : port_(port), epoll_(epoll_create1(0)) {}
  ~Reader() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    for (auto& [id, c] : clients_) ::close(c->fd);
    ::close(epoll_);
  }
  // Connect or close clients until there are n.
  void set(int n) {
    std::lock_guard lock(mutex_);
    while (static_cast<int>(clients_.size()) < n) {
      auto c = std::make_unique<Client>(port_);
      epoll_event ev{};
      ev.events = EPOLLIN;
      ev.data.u64 = next_id_;
      epoll_ctl(epoll_, EPOLL_CTL_ADD, c->fd, &ev);
      clients_.emplace(next_id_++, std::move(c));
    }
    while (static_cast<int>(clients_.size()) > n) {
      const auto last = std::prev(clients_.end());
      epoll_ctl(epoll_, EPOLL_CTL_DEL, last->second->fd, nullptr);
      ::close(last->second->fd);
      clients_.erase(last);
    }
  }
  void start() { thread_ = std::thread([this] { run(); }); }
  void record(bool on) {
    std::lock_guard lock(mutex_);
    recording_ = on;
    if (on) samples_ = {};
  }
  Samples take() {
    std::lock_guard lock(mutex_);
    return samples_;
  }

 private:
  void run() {
    epoll_event events[64];
    char control[256];
    while (!stop_) {
      const int n = epoll_wait(epoll_, events, 64, 100);
      std::lock_guard lock(mutex_);
      if (recording_ && n > 0) ++samples_.wakeups;
      for (int i = 0; i < n; ++i) {
        const auto it = clients_.find(events[i].data.u64);
        if (it == clients_.end()) continue;
        Client* c = it->second.get();
        for (;;) {
          if (c->len == c->buf.size()) c->buf.resize(2 * c->buf.size());
          iovec iov{c->buf.data() + c->len, c->buf.size() - c->len};
          msghdr msg{};
          msg.msg_iov = &iov;
          msg.msg_iovlen = 1;
          msg.msg_control = control;
          msg.msg_controllen = sizeof control;
          const ssize_t got = ::recvmsg(c->fd, &msg, 0);
          if (got <= 0) break;
          if (recording_) ++samples_.reads;
          const double now = unixNow();
          double kernel = 0;
          for (cmsghdr* cm = CMSG_FIRSTHDR(&msg); cm; cm = CMSG_NXTHDR(&msg, cm))
            if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SCM_TIMESTAMPNS) {
              timespec ts;
              std::memcpy(&ts, CMSG_DATA(cm), sizeof ts);
              kernel = static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
            }
          c->len += static_cast<std::size_t>(got);
          frames(*c, now, kernel);
        }
      }
    }
  }
  // Consume the complete frames in c's buffer. Server frames: FIN|opcode, length (7/16/64 bit),
  // no mask. A state message starts {"type":"state","stamp":…; if it comes in fragments, it is
  // timed when its last fragment is complete.
  void frames(Client& c, double now, double kernel) {
    std::size_t at = 0;
    for (;;) {
      const auto* p = reinterpret_cast<const unsigned char*>(c.buf.data() + at);
      const std::size_t have = c.len - at;
      if (have < 2) break;
      std::size_t header = 2, size = p[1] & 0x7f;
      if (size == 126) {
        if (have < 4) break;
        header = 4;
        size = std::size_t{p[2]} << 8 | p[3];
      } else if (size == 127) {
        if (have < 10) break;
        header = 10;
        size = 0;
        for (int k = 0; k < 8; ++k) size = size << 8 | p[2 + k];
      }
      if (have < header + size) break;
      const std::string_view text(c.buf.data() + at + header, std::min<std::size_t>(size, 64));
      constexpr std::string_view kState = R"({"type":"state","stamp":)";
      const int opcode = p[0] & 0x0f;
      const bool fin = (p[0] & 0x80) != 0;
      if (opcode == 1) {
        const bool state = text.substr(0, kState.size()) == kState;
        c.stamp = state ? std::strtod(std::string(text.substr(kState.size())).c_str(), nullptr) : 0;
        const auto at_seq = text.find(R"("seq":)");
        c.seq = state && at_seq != std::string_view::npos ? std::strtoull(std::string(text.substr(at_seq + 6)).c_str(), nullptr, 10) : 0;
      }
      if (fin && (opcode == 0 || opcode == 1) && c.stamp > 0) {  // the message's last fragment (under mutex_)
        if (recording_) {
          samples_.receipt.push_back(now - c.stamp);
          if (kernel > 0) samples_.kernel.push_back(kernel - c.stamp);
          if (c.last_seq > 0 && c.seq > c.last_seq + 1) samples_.lost += c.seq - c.last_seq - 1;
        }
        if (c.seq > 0) c.last_seq = c.seq;
        c.stamp = 0;
      }
      at += header + size;
    }
    if (at > 0) {
      std::memmove(c.buf.data(), c.buf.data() + at, c.len - at);
      c.len -= at;
    }
  }

  int port_;
  int epoll_;
  std::mutex mutex_;
  std::map<std::uint64_t, std::unique_ptr<Client>> clients_;
  std::uint64_t next_id_ = 1;
  bool recording_ = false;
  Samples samples_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// The cost of entering the kernel, timed every 50 ms while a phase runs: 200 getppid() system
// calls, the cheapest there is. On the development VM (PVM) every system call passes through the
// hypervisor, so a phase whose network path slowed down as a whole can be told apart from one in
// which only our threads were held up.
std::vector<double> syscallCostFor(double seconds) {
  std::vector<double> out;
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(seconds));
  auto next = std::chrono::steady_clock::now();
  while (next < end) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < 200; ++i) syscall(SYS_getppid);
    out.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 200);
    next += std::chrono::milliseconds(50);
    std::this_thread::sleep_until(std::min(next, end));
  }
  return out;
}

struct Result {
  std::string name;
  double p50 = 0, p99 = 0, k50 = 0, k99 = 0, jitter_p50 = 0, jitter_p99 = 0, cpu = 0, bench_cpu = 0, frames = 0, dropped = 0;
  double load0 = 0, load1 = 0, steal = 0, idle = 0;
};

// p50/p99 of a histogram between two scrapes, as "p50/p99" in µs.
std::string stage(const std::string& m0, const std::string& m1, const std::string& name) {
  const auto a = histogram(m0, name), b = histogram(m1, name);
  char out[64];
  std::snprintf(out, sizeof out, "%.0f/%.0f", quantileDelta(a, b, 0.5) * 1e6, quantileDelta(a, b, 0.99) * 1e6);
  return out;
}

using Hist = std::map<double, double>;

// A tick histogram's tail between two scrapes: how many ticks lay beyond each bound.
std::string tail(const Hist& a, const Hist& b) {
  if (b.empty()) return "-";
  const auto at = [](const Hist& h, double le) { return h.count(le) ? h.at(le) : 0.0; };
  const double total = b.rbegin()->second - at(a, b.rbegin()->first);
  char head[48];
  std::snprintf(head, sizeof head, "%.0f ticks:", total);
  std::string out = head;
  for (const double le : {50e-6, 100e-6, 200e-6, 500e-6, 1e-3, 2e-3, 5e-3}) {
    if (!b.count(le)) continue;
    char part[48];
    std::snprintf(part, sizeof part, " >%.0fus %.0f", le * 1e6, total - (b.at(le) - at(a, le)));
    out += part;
  }
  return out;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

double counter(const std::string& metrics, const std::string& name) {
  const auto at = metrics.find("\n" + name + " ");
  return at == std::string::npos ? 0 : std::stod(metrics.substr(at + name.size() + 2));
}

// One measured phase, kept for the pooled summary.
struct PhaseRecord {
  std::string name;
  int round = 0;  // 0: outside the rounds
  Samples samples;
  Hist jitter, run_queue;  // histogram deltas over the phase
  Hist spin_gap;
  double latency_p99 = 0, jitter_p99 = 0, cpu = 0;
  double dropped = 0, published = 0, dispatch_p50 = 0;  // the server's dropped and published frames; a connection takes a frame, p50
  int clients = 0;                       // responsive clients (a stalled one not counted)
};

void addDelta(Hist& into, const Hist& a, const Hist& b) {
  for (const auto& [le, count] : b) into[le] += count - (a.count(le) ? a.at(le) : 0.0);
}

double quantile(const Hist& h, double q) {
  Hist zero;
  for (const auto& [le, c] : h) zero[le] = 0;
  return quantileDelta(zero, h, q);
}

std::string range(const std::vector<double>& v, double scale, int decimals) {
  if (v.empty()) return "-";
  char out[64];
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  std::snprintf(out, sizeof out, "%.*f-%.*f", decimals, *lo * scale, decimals, *hi * scale);
  return out;
}

// The fan-out scaling run (--viewers 1,8,32,128): R rounds over the viewer counts, ascending and
// descending in turn so that a drift of the machine falls on the small and the large counts
// alike; then the largest count with a stalled client added, for frames lost by the responsive
// ones. The growth per added viewer is the least-squares slope of the pooled latency p50 over
// the viewer count, from the kernel's receive timestamps (the server's part: the bench client
// reads its sockets one after the other, which would add its own time per viewer) and, for
// comparison, from the bench client's receipt.
template <class Phase>
int scaling(const std::vector<int>& viewers, int rounds, double seconds, Phase& phase, std::vector<PhaseRecord>& records, int& round_now) {
  auto name = [](int n) { return std::to_string(n) + (n == 1 ? " viewer" : " viewers"); };
  for (int round = 1; round <= rounds; ++round) {
    round_now = round;
    std::printf("-- round %d of %d\n", round, rounds);
    std::vector<int> order = viewers;
    if (round % 2 == 0) std::reverse(order.begin(), order.end());
    for (const int n : order) phase(name(n), n, false);
  }
  round_now = 0;
  const int most = *std::max_element(viewers.begin(), viewers.end());
  const std::string check = name(most) + " + 1 stalled";
  phase(check, most, true);

  std::printf("\n== fan-out: %d rounds of %.0f s per viewer count, pooled\n", rounds, seconds);
  std::vector<double> xs, kernel_p50, receipt_p50;
  for (const int n : viewers) {
    Samples all;
    std::vector<double> dispatch;
    double dropped = 0;
    for (const auto& rec : records) {
      if (rec.name != name(n) || rec.round == 0) continue;
      all.kernel.insert(all.kernel.end(), rec.samples.kernel.begin(), rec.samples.kernel.end());
      all.receipt.insert(all.receipt.end(), rec.samples.receipt.begin(), rec.samples.receipt.end());
      all.lost += rec.samples.lost;
      dropped += rec.dropped;
      dispatch.push_back(rec.dispatch_p50);
    }
    xs.push_back(n);
    kernel_p50.push_back(percentile(all.kernel, 0.5));
    receipt_p50.push_back(percentile(all.receipt, 0.5));
    std::printf("%-14s latency p50 %7.1f us (kernel receive) %7.1f us (bench receipt), p99 %7.1f us | connection takes it p50 %s us"
                " | %zu frames, %llu lost, %.0f dropped by the server\n",
                name(n).c_str(), kernel_p50.back() * 1e6, receipt_p50.back() * 1e6, percentile(all.kernel, 0.99) * 1e6,
                range(dispatch, 1e6, 0).c_str(), all.receipt.size(), static_cast<unsigned long long>(all.lost), dropped);
  }
  auto slope = [&](const std::vector<double>& ys) {
    const double count = static_cast<double>(xs.size());
    double mx = 0, my = 0;
    for (std::size_t i = 0; i < xs.size(); ++i) mx += xs[i] / count, my += ys[i] / count;
    double sxy = 0, sxx = 0;
    for (std::size_t i = 0; i < xs.size(); ++i) sxy += (xs[i] - mx) * (ys[i] - my), sxx += (xs[i] - mx) * (xs[i] - mx);
    return sxx > 0 ? sxy / sxx : 0.0;
  };
  const double growth = slope(kernel_p50), growth_receipt = slope(receipt_p50);
  const double ends = (kernel_p50.back() - kernel_p50.front()) / (xs.back() - xs.front());
  std::printf("growth per added viewer: %.2f us per connection (least squares over %zu counts; first to last %.2f us), bench receipt %.2f us;"
              " goal <= 3 us per connection: %s\n",
              growth * 1e6, xs.size(), ends * 1e6, growth_receipt * 1e6, growth <= 3e-6 ? "met" : "NOT met");
  for (const auto& rec : records)
    if (rec.name == check) {
      const std::size_t frames = rec.samples.receipt.size();
      // Every published frame, to every responsive viewer (but for the frames in flight when the
      // recording started and stopped), and no gap in any viewer's seq.
      const double expected = rec.clients * rec.published;
      const bool ok = rec.samples.lost == 0 && static_cast<double>(frames) >= 0.98 * expected;
      std::printf("no frame lost by the responsive viewers: %d viewers, %.0f frames published (%.1f Hz), %zu received of %.0f, %llu lost;"
                  " the server dropped %.0f (the stalled client's): %s\n",
                  rec.clients, rec.published, rec.published / seconds, frames, expected, static_cast<unsigned long long>(rec.samples.lost),
                  rec.dropped, ok ? "met" : "NOT met");
    }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string port;
  int pid = 0, clients = 32, rounds = 4;
  double seconds = 5;
  std::vector<int> viewers;  // --viewers: the fan-out scaling run instead of the rounds below
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--port") port = argv[i + 1];
    else if (a == "--pid") pid = std::atoi(argv[i + 1]);
    else if (a == "--clients") clients = std::atoi(argv[i + 1]);
    else if (a == "--seconds") seconds = std::atof(argv[i + 1]);
    else if (a == "--rounds") rounds = std::max(1, std::atoi(argv[i + 1]));
    else if (a == "--viewers") {
      std::istringstream list(argv[i + 1]);
      for (std::string item; std::getline(list, item, ',');)
        if (const int n = std::atoi(item.c_str()); n > 0) viewers.push_back(n);
      if (viewers.size() < 2) {
        std::fprintf(stderr, "--viewers: at least two viewer counts, e.g. 1,8,32,128\n");
        return 2;
      }
    }
  }
  if (port.empty() || pid <= 0) {
    std::fprintf(stderr, "usage: %s --port P --pid SERVER_PID [--clients 32] [--seconds 5] [--rounds 4] [--viewers 1,8,32,128]\n", argv[0]);
    return 2;
  }
  Reader reader(std::stoi(port));
  reader.start();
  std::vector<PhaseRecord> records;
  int round_now = 0;

  auto phase = [&](const std::string& name, int n, bool with_stalled) {
    reader.set(n);
    int stalled = -1;
    if (with_stalled) {
      // Upgrades, then never reads: its tiny receive buffer and the server's send buffer fill.
      stalled = connectTo(std::stoi(port), 2048);
      sendAll(stalled, kUpgrade);
      std::this_thread::sleep_for(std::chrono::seconds(2));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    reader.record(true);
    Result r;
    r.name = name;
    r.load0 = loadAverage();
    const std::string m0 = get(port, "/metrics");
    const CpuTimes machine0 = cpuTimes();
    const double cpu0 = cpuSeconds(pid), self0 = selfCpuSeconds();
    const auto threads0 = threadStats(pid);
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<double> syscall_cost = syscallCostFor(seconds);
    const double cpu1 = cpuSeconds(pid), self1 = selfCpuSeconds();
    const auto threads1 = threadStats(pid);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const CpuTimes machine1 = cpuTimes();
    r.steal = 100.0 * (machine1.steal - machine0.steal) / wall;
    r.idle = 100.0 * (machine1.idle - machine0.idle) / wall;
    const std::string m1 = get(port, "/metrics");
    reader.record(false);
    if (stalled >= 0) ::close(stalled);
    r.load1 = loadAverage();
    const Samples s = reader.take();
    r.p50 = percentile(s.receipt, 0.5);
    r.p99 = percentile(s.receipt, 0.99);
    r.k50 = percentile(s.kernel, 0.5);
    r.k99 = percentile(s.kernel, 0.99);
    const auto h0 = histogram(m0, "capstack_loop_jitter_seconds"), h1 = histogram(m1, "capstack_loop_jitter_seconds");
    const auto w0 = histogram(m0, "capstack_loop_runqueue_wait_seconds"), w1 = histogram(m1, "capstack_loop_runqueue_wait_seconds");
    r.jitter_p50 = quantileDelta(h0, h1, 0.5);
    r.jitter_p99 = quantileDelta(h0, h1, 0.99);
    r.cpu = 100.0 * (cpu1 - cpu0) / wall;
    r.bench_cpu = 100.0 * (self1 - self0) / wall;
    r.frames = static_cast<double>(s.receipt.size());
    r.dropped = counter(m1, "capstack_state_frames_dropped_total") - counter(m0, "capstack_state_frames_dropped_total");
    std::printf("%-24s latency p50 %6.3f ms p99 %6.3f ms (kernel p50 %6.3f p99 %6.3f) | jitter p50 %5.1f us p99 %6.1f us"
                " | CPU server %5.1f %% bench %5.1f %% | %6.0f frames, %4.0f dropped, %llu lost | load %.2f-%.2f | steal %.1f %% idle %.0f %%\n",
                r.name.c_str(), r.p50 * 1e3, r.p99 * 1e3, r.k50 * 1e3, r.k99 * 1e3, r.jitter_p50 * 1e6, r.jitter_p99 * 1e6,
                r.cpu, r.bench_cpu, r.frames, r.dropped, static_cast<unsigned long long>(s.lost), r.load0, r.load1, r.steal, r.idle);
    // Where a frame's time goes, p50/p99 in µs from its tick's stamp (the server's histograms).
    std::printf("%-24s   server p50/p99 us: publisher awake %s, encode %s, connection takes it %s, written %s\n", "",
                stage(m0, m1, "capstack_stream_wake_seconds").c_str(), stage(m0, m1, "capstack_publish_seconds").c_str(),
                stage(m0, m1, "capstack_stream_dispatch_seconds").c_str(), stage(m0, m1, "capstack_stream_written_seconds").c_str());
    const auto g0 = histogram(m0, "capstack_loop_spin_gap_seconds"), g1 = histogram(m1, "capstack_loop_spin_gap_seconds");
    std::printf("%-24s   late ticks: %s | run-queue wait: %s | gap in the spin: %s | system call p50/p90 %.2f/%.2f us\n", "",
                tail(h0, h1).c_str(), tail(w0, w1).c_str(), tail(g0, g1).c_str(), percentile(syscall_cost, 0.5) * 1e6,
                percentile(syscall_cost, 0.9) * 1e6);
    std::printf("%-24s   threads: %s | server sessions %.0f | bench reads per frame %.2f, wake-ups per frame %.2f\n", "",
                threadReport(threads0, threads1, wall).c_str(), counter(m1, "capstack_clients"),
                static_cast<double>(s.reads) / std::max(1.0, r.frames), static_cast<double>(s.wakeups) / std::max(1.0, r.frames));
    std::fflush(stdout);

    PhaseRecord rec;
    rec.name = name;
    rec.round = round_now;
    rec.samples = s;
    addDelta(rec.jitter, h0, h1);
    addDelta(rec.run_queue, w0, w1);
    rec.latency_p99 = r.p99;
    rec.jitter_p99 = r.jitter_p99;
    rec.cpu = r.cpu;
    rec.dropped = r.dropped;
    rec.published = counter(m1, "capstack_state_frames_published_total") - counter(m0, "capstack_state_frames_published_total");
    rec.dispatch_p50 = quantileDelta(histogram(m0, "capstack_stream_dispatch_seconds"), histogram(m1, "capstack_stream_dispatch_seconds"), 0.5);
    rec.clients = n;
    addDelta(rec.spin_gap, g0, g1);
    records.push_back(std::move(rec));
  };
  if (!viewers.empty()) return scaling(viewers, rounds, seconds, phase, records, round_now);
  const std::string many = std::to_string(clients) + " clients";
  const std::string many_stalled = many + " + 1 stalled";
  phase("1 client", 1, false);
  // Interleaved rounds: the machine's slow drifts fall on every kind of phase alike instead of on
  // whichever ran last.
  for (int round = 1; round <= rounds; ++round) {
    round_now = round;
    std::printf("-- round %d of %d\n", round, rounds);
    phase("idle (no clients)", 0, false);
    phase(many, clients, false);
    phase(many_stalled, clients, true);
  }

  struct Pooled {
    double latency_p50 = 0, latency_p99 = 0, jitter_p99 = 0;
  };
  auto pool = [&](const std::string& name, bool print) {
    Samples all;
    Hist jitter, run_queue, spin_gap;
    std::vector<double> latency_p99, jitter_p99;
    double cpu = 0;
    int n = 0;
    for (const auto& rec : records) {
      if (rec.name != name || rec.round == 0) continue;
      all.receipt.insert(all.receipt.end(), rec.samples.receipt.begin(), rec.samples.receipt.end());
      for (const auto& [le, c] : rec.jitter) jitter[le] += c;
      for (const auto& [le, c] : rec.run_queue) run_queue[le] += c;
      for (const auto& [le, c] : rec.spin_gap) spin_gap[le] += c;
      if (!rec.samples.receipt.empty()) latency_p99.push_back(rec.latency_p99);
      jitter_p99.push_back(rec.jitter_p99);
      cpu += rec.cpu;
      ++n;
    }
    Pooled out{percentile(all.receipt, 0.5), percentile(all.receipt, 0.99), quantile(jitter, 0.99)};
    if (print && n > 0)
      std::printf("%-24s latency %6.3f / %6.3f ms (%s) | jitter %5.1f / %6.1f us (%s) | CPU server %.1f %%\n%-24s   late %s\n"
                  "%-24s   run-queue wait %s\n%-24s   gap in the spin %s\n",
                  name.c_str(), out.latency_p50 * 1e3, out.latency_p99 * 1e3, range(latency_p99, 1e3, 2).c_str(),
                  quantile(jitter, 0.5) * 1e6, out.jitter_p99 * 1e6, range(jitter_p99, 1e6, 0).c_str(), cpu / n, "",
                  tail({}, jitter).c_str(), "", tail({}, run_queue).c_str(), "", tail({}, spin_gap).c_str());
    return out;
  };
  auto verdict = [&] {
    const Pooled a = pool(many, false), b = pool(many_stalled, false);
    auto met = [](bool ok) { return ok ? "met" : "NOT met"; };
    std::printf("goals, %d clients: latency p99 < 2 ms %s (%.3f ms), jitter p99 < 200 us %s (%.0f us); with the stalled client: %s (%.3f ms), %s (%.0f us)\n",
                clients, met(a.latency_p99 < 2e-3), a.latency_p99 * 1e3, met(a.jitter_p99 < 200e-6), a.jitter_p99 * 1e6,
                met(b.latency_p99 < 2e-3), b.latency_p99 * 1e3, met(b.jitter_p99 < 200e-6), b.jitter_p99 * 1e6);
  };
  const std::vector<std::string> kinds{"idle (no clients)", many, many_stalled};
  std::printf("\n== all %d rounds of %.0f s per phase, pooled: p50 / p99 (each round's p99 min-max)\n", rounds, seconds);
  for (const auto& k : kinds) pool(k, true);
  verdict();
  // Round by round: did both goals hold, and was the phase with the stalled client the worse of
  // the two? Without an effect of the stalled client it is worse in about half the rounds.
  int met_many = 0, met_stalled = 0, worse_latency = 0, worse_jitter = 0, paired = 0;
  for (int round = 1; round <= rounds; ++round) {
    const PhaseRecord *a = nullptr, *b = nullptr;
    for (const auto& rec : records) {
      if (rec.round != round) continue;
      if (rec.name == many) a = &rec;
      if (rec.name == many_stalled) b = &rec;
    }
    if (!a || !b) continue;
    ++paired;
    met_many += a->latency_p99 < 2e-3 && a->jitter_p99 < 200e-6;
    met_stalled += b->latency_p99 < 2e-3 && b->jitter_p99 < 200e-6;
    worse_latency += b->latency_p99 > a->latency_p99;
    worse_jitter += b->jitter_p99 > a->jitter_p99;
  }
  std::printf("rounds meeting both goals: %d of %d with %d clients, %d of %d with the stalled client added; the stalled client's"
              " phase had the higher latency p99 in %d and the higher jitter p99 in %d of %d rounds\n",
              met_many, paired, clients, met_stalled, paired, worse_latency, worse_jitter, paired);
  return 0;
}
