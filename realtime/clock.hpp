#pragma once
// The two clocks of the rig. Both are real-time safe (vDSO reads, no system
// call on Linux x86-64).
#include <time.h>

#include <cstdint>

namespace relayrig::realtime {

// [us] wall-clock time (CLOCK_REALTIME), the `utime` stamp of every message the
// contract sends that is not plant time (docs/lcm-contract.md).
inline std::int64_t wall_utime() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

// [ns] monotonic time (CLOCK_MONOTONIC), for deadlines and latencies.
inline std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

// Sleeps until the monotonic time `until_ns` (an absolute deadline: no drift
// from the time spent before the call). Returns at once if it has passed.
// Real-time safe; wakes within the thread's timer slack (realtime/thread_setup.hpp
// asks for 1 us) plus the scheduler's latency.
inline void sleep_until(std::int64_t until_ns) {
  if (monotonic_ns() >= until_ns) return;
  const timespec ts{static_cast<time_t>(until_ns / 1000000000), static_cast<long>(until_ns % 1000000000)};
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
}

}  // namespace relayrig::realtime
