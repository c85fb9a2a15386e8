#pragma once
// Pins the calling thread to one CPU (--control-cpu: the control loop, and the publisher when it
// shares the loop's CPU). Returns 0 or the error number of pthread_setaffinity_np.

#include <pthread.h>
#include <sched.h>

namespace capstack::server {

inline int pinCurrentThread(int cpu) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  return pthread_setaffinity_np(pthread_self(), sizeof set, &set);
}

}  // namespace capstack::server
