#pragma once
// The one bounded wait of the cross-process tests: dispatch what the bus brings
// (in 5 ms waits) until `pred` holds or `timeout` has passed.
#include <chrono>

namespace relayrig::testing {

// True if pred() held within `timeout`. `Bus` is bus::lcm_bus or anything with wait(duration).
template <class Bus, class Pred>
bool listen_until(Bus& bus, Pred pred, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    bus.wait(std::chrono::milliseconds(5));
  }
  return true;
}

}  // namespace relayrig::testing
