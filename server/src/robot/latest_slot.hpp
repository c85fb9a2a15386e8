#pragma once
// A newest-wins slot between one producer thread and one consumer thread (a triple buffer): the
// producer fills back() and publish()es it, the consumer take()s the newest published value into
// front(). Neither side ever waits, locks or allocates; values the consumer did not take in time
// are overwritten. The three values are constructed up front (preallocated vectors).

#include <array>
#include <atomic>
#include <cstdint>

namespace capstack::server {

template <class T>
class LatestSlot {
 public:
  explicit LatestSlot(const T& initial) : values_{initial, initial, initial} {}

  // Producer.
  T& back() { return values_[back_]; }
  void publish() { back_ = middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh), std::memory_order_acq_rel) & kIndex; }

  // Consumer: true when a value was published since the last take (front() is then the newest).
  bool take() {
    if ((middle_.load(std::memory_order_acquire) & kFresh) == 0) return false;
    front_ = middle_.exchange(front_, std::memory_order_acq_rel) & kIndex;
    return true;
  }
  const T& front() const { return values_[front_]; }

 private:
  static constexpr std::uint8_t kIndex = 3, kFresh = 4;
  std::array<T, 3> values_;
  std::uint8_t back_ = 0, front_ = 2;
  std::atomic<std::uint8_t> middle_{1};
};

}  // namespace capstack::server
