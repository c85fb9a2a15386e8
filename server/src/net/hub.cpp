#include "net/hub.hpp"

#include "foxglove/encoder.hpp"
#include "loop/thread_affinity.hpp"
#include "net/session.hpp"
#include "protocol/state_json.hpp"
#include "state/unix_time.hpp"

#include <pthread.h>

#include <chrono>

namespace capstack::server {

Hub::Hub(ControlLoop& loop, Metrics& metrics, const ServerOptions& options)
    : loop_(loop), metrics_(metrics), options_(options), foxglove_(std::make_unique<foxglove::Encoder>(loop)) {}

Hub::~Hub() { stopPublisher(); }

std::uint64_t Hub::add(const std::shared_ptr<Session>& session) {
  std::lock_guard lock(mutex_);
  const std::uint64_t id = next_id_++;
  sessions_[id] = session;
  return id;
}

void Hub::remove(std::uint64_t id) {
  std::lock_guard lock(mutex_);
  sessions_.erase(id);
}

std::size_t Hub::sessionCount() const {
  std::lock_guard lock(mutex_);
  return sessions_.size();
}

void Hub::sessions(std::vector<std::shared_ptr<Session>>& out) const {
  out.clear();
  std::lock_guard lock(mutex_);
  for (const auto& [id, weak] : sessions_)
    if (auto s = weak.lock()) out.push_back(std::move(s));
}

SharedText Hub::latestState() const {
  std::lock_guard lock(state_mutex_);
  return latest_state_;
}

void Hub::startPublisher(int cpu) {
  stop_ = false;
  publisher_ = std::thread([this, cpu] {
    pthread_setname_np(pthread_self(), "capstack-pub");
    if (cpu >= 0) pinCurrentThread(cpu);  // failing: it runs where the io threads do
    publish();
  });
}

void Hub::stopPublisher() {
  stop_ = true;
  loop_.poke();
  if (publisher_.joinable()) publisher_.join();
}

void Hub::closeAll() {
  shutting_down_ = true;
  const auto text = std::make_shared<const std::string>(R"({"type":"event","event":"shutdown"})");
  std::vector<std::shared_ptr<Session>> all;
  sessions(all);
  for (const auto& s : all) {
    s->deliver(text);
    s->shutdown();
  }
}

void Hub::publish() {
  auto& wake = loop_.wakeups();
  std::uint64_t seen = wake.load(std::memory_order_acquire);
  std::uint64_t frames_seen = loop_.framesDue();
  std::uint64_t seq = 0;
  std::vector<Outgoing> outbox;
  std::vector<std::shared_ptr<Session>> targets;
  std::map<std::uint64_t, std::shared_ptr<Session>> by_id;
  while (!stop_.load()) {
    wake.wait(seen, std::memory_order_acquire);
    seen = wake.load(std::memory_order_acquire);
    if (stop_.load()) break;

    loop_.takeOutbox(outbox);
    if (!outbox.empty()) {
      sessions(targets);
      by_id.clear();
      for (const auto& s : targets) by_id.emplace(s->id(), s);
      for (auto& m : outbox) {
        if (m.session == 0) {
          for (const auto& s : targets)
            if (s->wantsEvents()) s->deliver(m.text);
        } else if (const auto it = by_id.find(m.session); it != by_id.end()) {
          it->second->deliver(std::move(m.text));
        }
      }
      outbox.clear();
      // Holding sessions between wake-ups would keep closed ones alive until the next reply.
      by_id.clear();
      targets.clear();
    }

    const std::uint64_t due = loop_.framesDue();
    if (due == frames_seen) continue;
    frames_seen = due;
    if (!loop_.snapshots().update()) continue;
    const Snapshot& snap = loop_.snapshots().front();
    metrics_.stream_wake_seconds.observe(unixNow() - snap.stamp);
    const auto t0 = std::chrono::steady_clock::now();
    auto frame = std::make_shared<const std::string>(protocol::stateFrame(snap, ++seq, loop_.pairNames()));
    metrics_.publish_seconds.observe(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    metrics_.frames_published.fetch_add(1, std::memory_order_relaxed);
    {
      std::lock_guard lock(state_mutex_);
      latest_state_ = frame;
    }
    sessions(targets);
    foxglove_->begin(snap);
    PublishedFrame published{snap, frame, *foxglove_};
    for (const auto& s : targets) s->offer(published);
    targets.clear();
  }
}

}  // namespace capstack::server
