#include "net/hub.hpp"

#include "foxglove/encoder.hpp"
#include "loop/thread_affinity.hpp"
#include "net/session.hpp"
#include "protocol/state_json.hpp"
#include "state/unix_time.hpp"

#include <boost/asio/post.hpp>

#include <pthread.h>

#include <algorithm>
#include <chrono>

namespace capstack::server {

Hub::Hub(ControlLoop& loop, Metrics& metrics, const ServerOptions& options)
    : loop_(loop),
      metrics_(metrics),
      options_(options),
      registry_(std::make_shared<const Registry>()),
      foxglove_(std::make_unique<foxglove::Encoder>(loop)) {}

Hub::~Hub() { stopPublisher(); }

std::uint64_t Hub::add(const std::shared_ptr<Session>& session) {
  std::lock_guard lock(mutex_);
  const std::uint64_t id = next_id_++;
  auto next = std::make_shared<Registry>(*registry_);
  next->emplace_back(id, session);
  registry_ = std::move(next);
  return id;
}

void Hub::remove(std::uint64_t id) {
  std::lock_guard lock(mutex_);
  auto next = std::make_shared<Registry>();
  next->reserve(registry_->size());
  for (const auto& entry : *registry_)
    if (entry.first != id) next->push_back(entry);
  registry_ = std::move(next);
}

std::size_t Hub::sessionCount() const {
  std::lock_guard lock(mutex_);
  return registry_->size();
}

std::shared_ptr<const Hub::Registry> Hub::registry() const {
  std::lock_guard lock(mutex_);
  return registry_;
}

void Hub::sessions(std::vector<std::shared_ptr<Session>>& out) const {
  out.clear();
  const auto all = registry();
  for (const auto& [id, weak] : *all)
    if (auto s = weak.lock()) out.push_back(std::move(s));
}

void Hub::changeSubscriptions(std::uint32_t removed, std::uint32_t added) {
  for (std::size_t t = 0; t < subscribers_.size(); ++t) {
    if (removed & (1u << t)) subscribers_[t].fetch_sub(1, std::memory_order_relaxed);
    if (added & (1u << t)) subscribers_[t].fetch_add(1, std::memory_order_relaxed);
  }
}

std::uint32_t Hub::subscribedTopics() const {
  std::uint32_t mask = 0;
  for (std::size_t t = 0; t < subscribers_.size(); ++t)
    if (subscribers_[t].load(std::memory_order_relaxed) > 0) mask |= 1u << t;
  return mask;
}

SharedText Hub::latestState() const {
  std::lock_guard lock(state_mutex_);
  return latest_state_;
}

void Hub::startPublisher(boost::asio::io_context& io, int cpu) {
  lanes_.clear();
  for (int i = 0; i < std::max(1, options_.io_threads); ++i) lanes_.push_back(boost::asio::make_strand(io));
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
  // The lanes are strands of the io_context, which the hub outlives: let them go with it (a job
  // still queued keeps its strand alive until the context destroys it).
  lanes_.clear();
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
    auto published = std::make_shared<StreamFrame>();
    published->seq = seq;
    published->time = snap.time;
    published->stamp = snap.stamp;
    published->native = std::move(frame);
    if (const std::uint32_t topics = subscribedTopics() & ~(1u << static_cast<unsigned>(foxglove::Topic::Events))) {
      foxglove_->begin(snap);
      published->foxglove_stamp_ns = foxglove_->stampNs();
      for (std::size_t t = 0; t < foxglove::kTopicCount; ++t)
        if (topics & (1u << t)) published->foxglove[t] = foxglove_->payload(static_cast<foxglove::Topic>(t));
    }
    fanOut(std::move(published));
  }
}

// One job per lane, all posted at once. Lane k hands the frame to the sessions whose id is k
// modulo the lane count; a session's offer runs the session's strand inline when that strand is
// idle (the job runs on an io thread), so its write starts right there, with no further trip
// through the io_context per session.
void Hub::fanOut(std::shared_ptr<const StreamFrame> frame) {
  auto sessions = registry();
  const std::size_t n = sessions->size();
  if (n == 0 || lanes_.empty()) return;
  const std::size_t lanes = lanes_.size();
  const std::size_t start = static_cast<std::size_t>(fanouts_++ % n);  // nobody is always served last
  for (std::size_t k = 0; k < lanes; ++k)
    boost::asio::post(lanes_[k], [frame, sessions, start, k, lanes] {
      const Registry& all = *sessions;
      const std::size_t count = all.size();
      for (std::size_t i = 0; i < count; ++i) {
        const auto& [id, weak] = all[(start + i) % count];
        if (id % lanes != k) continue;
        if (const auto s = weak.lock()) s->offer(frame);
      }
    });
}

}  // namespace capstack::server
