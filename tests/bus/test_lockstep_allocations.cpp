// Both ends of the lockstep exchange, stepped in one thread over one LCM
// instance, or over one socket of the real-time channels' own transport
// (bus/udp_bus.hpp), allocate nothing per step once warm, as seen by the
// malloc-level guard (support/alloc_counter.hpp): encode, framing, publish, the
// wait, dispatch and decode of the real-time types all run without the heap.
#include <gtest/gtest.h>

#include <cstdlib>
#include <thread>

#include "bus/lcm_bus.hpp"
#include "bus/lockstep.hpp"
#include "bus/udp_bus.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"
#include "support/alloc_counter.hpp"

namespace relayrig {
namespace {

struct loop_result {
  std::int64_t allocations = 0;
  std::int64_t answered = 0;
};

// Plant and controller ends on `bus`; the plant's wait dispatches the
// controller's handler, which answers into the same bus (a multicast socket
// hears its own datagrams).
template <class Bus = bus::lcm_bus>
loop_result run_links(const std::string& url, int warmup_steps, int measured_steps) {
  Bus lcm(url);
  auto control = [](const scalar_sensors_t& s, scalar_actuation_t& a) { a.u = 0.5 * s.y; };
  bus::lockstep_controller_link<scalar_sensors_t, scalar_actuation_t, decltype(control), Bus> controller(
      lcm, "RIG.alloc.SCALAR_SENSORS", "RIG.alloc.SCALAR_ACTUATION", control);
  bus::lockstep_plant_link<scalar_sensors_t, scalar_actuation_t, Bus> plant(
      lcm, "RIG.alloc.SCALAR_SENSORS", "RIG.alloc.SCALAR_ACTUATION",
      {std::chrono::microseconds(200000), 25});
  scalar_sensors_t s{};
  scalar_actuation_t a{};
  loop_result r;
  auto step = [&](std::int64_t k) {
    s.step = k;
    s.y = static_cast<double>(k);
    plant.publish(s);
    if (plant.wait_for_answer(k, a) == bus::wait_status::answered) ++r.answered;
  };
  std::int64_t k = 0;
  for (; k < warmup_steps; ++k) step(k);
  testing::allocation_scope scope;
  for (; k < warmup_steps + measured_steps; ++k) step(k);
  r.allocations = scope.count();
  return r;
}

TEST(LockstepAllocations, BothLinksOverUdpmAllocateNothingPerStep) {
  // The real transport (the test runs in the private network namespace).
  const auto r = run_links("udpm://239.255.76.67:7667?ttl=0", 200, 5000);
  EXPECT_EQ(r.answered, 5200);
  EXPECT_EQ(r.allocations, 0);
}

TEST(LockstepAllocations, BothLinksOverTheRealtimeUdpTransportAllocateNothingPerStep) {
  // The same links on the real-time channels' own socket (LCM's datagrams
  // framed by firmware/link/lcm_udp.h), on a port of its own.
  const auto r = run_links<bus::udp_bus>("udpm://239.255.76.67:7683?ttl=0", 200, 5000);
  EXPECT_EQ(r.answered, 5200);
  EXPECT_EQ(r.allocations, 0);
}

TEST(LockstepAllocations, MemqProviderAllocatesPerMessageItself) {
  // LCM's in-process provider copies every published message into a fresh
  // heap block (lcm_memq.c: memq_msg_new). The links are the same code as over
  // udpm above; this pins down that the allocations seen on memq are the
  // provider's, a fixed number per message, so that nobody mistakes them for
  // the links' (the real-time processes never use memq).
  const auto few = run_links("memq://", 50, 100);
  const auto many = run_links("memq://", 50, 1000);
  EXPECT_EQ(few.answered, 150);
  EXPECT_EQ(many.answered, 1050);
  ASSERT_GT(few.allocations, 0);
  EXPECT_EQ(many.allocations % 1000, 0);
  EXPECT_EQ(many.allocations / 1000, few.allocations / 100) << "allocations per step must not grow";
}

TEST(AllocationGuard, CountsMallocCallocAndReallocFromCCode) {
  testing::allocation_scope scope;
  // volatile function pointers: the compiler may not elide or merge the calls.
  void* (*volatile m)(std::size_t) = &std::malloc;
  void* (*volatile c)(std::size_t, std::size_t) = &std::calloc;
  void* (*volatile re)(void*, std::size_t) = &std::realloc;
  void* p = m(24);
  void* q = c(4, 8);
  p = re(p, 4096);
  EXPECT_EQ(scope.count(), 3);
  std::free(p);
  std::free(q);
  EXPECT_EQ(scope.count(), 3) << "free is not an allocation";
}

TEST(AllocationGuard, ThisThreadScopeIgnoresOtherThreadsAllThreadsScopeSeesThem) {
  testing::allocation_scope mine;
  testing::allocation_scope every(testing::all_threads);
  std::thread other([] {
    void* (*volatile m)(std::size_t) = &std::malloc;
    std::free(m(64));
  });
  const auto before_join = mine.count();  // std::thread's own start-up allocates on this thread
  other.join();
  EXPECT_EQ(mine.count(), before_join);
  EXPECT_GE(every.count(), before_join + 1);
}

}  // namespace
}  // namespace relayrig
