#pragma once
// A connected WebSocket client, whichever protocol it speaks (the native JSON protocol or the
// Foxglove WebSocket protocol): what the hub needs to route loop replies, events and published
// snapshots to it.

#include "foxglove/channels.hpp"
#include "loop/control_loop.hpp"

#include <array>
#include <cstdint>
#include <memory>

namespace capstack::server {

// One published snapshot as every session receives it: immutable, shared by all of them and
// encoded once for all on the publisher thread (the native state frame always, each Foxglove
// channel only when some session subscribes to it).
struct StreamFrame {
  std::uint64_t seq = 0;  // the native frame's "seq": increasing, one per published frame
  double time = 0.0;      // control time of its tick [s]
  double stamp = 0.0;     // the end of its tick [Unix s]
  SharedText native;
  std::uint64_t foxglove_stamp_ns = 0;
  std::array<SharedText, foxglove::kTopicCount> foxglove;  // by Topic; null: nobody subscribed
};
using SharedFrame = std::shared_ptr<const StreamFrame>;

class Session {
 public:
  virtual ~Session() = default;
  virtual std::uint64_t id() const = 0;
  // Thread-safe (they post to the session's strand).
  virtual void deliver(SharedText message) = 0;  // a loop reply (native JSON) or an event
  virtual void shutdown() = 0;
  virtual bool wantsEvents() const = 0;
  // Thread-safe, called on an io thread by the hub's fan-out: hands the frame to the session's
  // strand (inline when the strand is idle), which takes what it wants of it, newest first.
  virtual void offer(const SharedFrame& frame) = 0;
};

}  // namespace capstack::server
