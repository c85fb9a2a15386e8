#pragma once
// Wall-clock time as Unix seconds: the `stamp` of state frames and events, and the clock the
// stream-stage histograms and capture times are measured against (clients compare with theirs).

#include <chrono>

namespace capstack::server {

inline double unixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace capstack::server
