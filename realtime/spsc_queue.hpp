#pragma once
// A bounded wait-free queue from one producer thread to one consumer thread
// (the style of realtime_tools' wait-free publisher): the real-time thread
// hands housekeeping to a normal thread, and a normal thread hands commands to
// the real-time thread, latched there at a step boundary. Neither side ever
// blocks, locks or allocates; a push into a full queue drops the new element
// and counts it, so the real-time side never waits for a slow consumer.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace relayrig::realtime {

template <class T, std::size_t Capacity>
class spsc_queue {
  static_assert(std::is_trivially_copyable_v<T>, "elements are copied by value between threads");
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0, "capacity must be a power of two");

 public:
  // Producer side. Real-time safe. False (and counted) when full.
  bool push(const T& value) {
    const std::uint64_t tail = tail_.load(std::memory_order_relaxed);
    if (tail - head_.load(std::memory_order_acquire) >= Capacity) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    slots_[tail & (Capacity - 1)] = value;
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  // Consumer side. Real-time safe. False when empty.
  bool pop(T& out) {
    const std::uint64_t head = head_.load(std::memory_order_relaxed);
    if (head == tail_.load(std::memory_order_acquire)) return false;
    out = slots_[head & (Capacity - 1)];
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  // Elements refused because the queue was full; any thread.
  std::int64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }
  static constexpr std::size_t capacity() { return Capacity; }

 private:
  std::array<T, Capacity> slots_{};
  alignas(64) std::atomic<std::uint64_t> head_{0};  // next to pop (consumer)
  alignas(64) std::atomic<std::uint64_t> tail_{0};  // next to push (producer)
  std::atomic<std::int64_t> dropped_{0};
};

}  // namespace relayrig::realtime
