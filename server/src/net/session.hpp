#pragma once
// A connected WebSocket client, whichever protocol it speaks (the native JSON protocol or the
// Foxglove WebSocket protocol): what the hub needs to route loop replies, events and published
// snapshots to it.

#include "loop/control_loop.hpp"

#include <cstdint>

namespace capstack::foxglove {
class Encoder;
}

namespace capstack::server {

// One published snapshot as the sessions see it, on the publisher thread. Each representation is
// encoded once for all sessions: the native state frame eagerly, the Foxglove channels on demand.
struct PublishedFrame {
  const Snapshot& snapshot;
  SharedText native;
  foxglove::Encoder& foxglove;
};

class Session {
 public:
  virtual ~Session() = default;
  virtual std::uint64_t id() const = 0;
  // Thread-safe (they post to the session's strand).
  virtual void deliver(SharedText message) = 0;  // a loop reply (native JSON) or an event
  virtual void shutdown() = 0;
  virtual bool wantsEvents() const = 0;
  // Publisher thread only: the session takes what it wants of the frame.
  virtual void offer(PublishedFrame& frame) = 0;
};

}  // namespace capstack::server
