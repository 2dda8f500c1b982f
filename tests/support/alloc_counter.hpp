#pragma once
// A test guard that counts heap allocations (style: Drake's LimitMalloc).
// Linking alloc_counter.cpp into a test binary replaces the C allocator entry
// points (malloc, calloc, realloc, aligned_alloc, posix_memalign, memalign,
// valloc) and the global operator new, so that allocations from C libraries
// (LCM and its GLib), from Eigen and from the standard library are all seen.
//   relayrig::testing::allocation_scope scope;   // counts this thread's
//   ... the real-time loop under test ...
//   EXPECT_EQ(scope.count(), 0);
// Counting per thread is what a real-time proof needs: the loop's own thread
// must not allocate, while a library's helper thread (LCM's receive thread, a
// housekeeping thread) may. allocation_scope(all_threads) counts every thread.
// Not for sanitizer builds (ASan replaces the same entry points).
#include <cstdint>

namespace relayrig::testing {

std::int64_t allocations_so_far();         // every thread, since start
std::int64_t thread_allocations_so_far();  // the calling thread, since it started

struct all_threads_t {};
inline constexpr all_threads_t all_threads{};

class allocation_scope {
 public:
  allocation_scope() : all_(false), start_(thread_allocations_so_far()) {}
  explicit allocation_scope(all_threads_t) : all_(true), start_(allocations_so_far()) {}
  std::int64_t count() const { return (all_ ? allocations_so_far() : thread_allocations_so_far()) - start_; }

 private:
  bool all_;
  std::int64_t start_;
};

}  // namespace relayrig::testing
