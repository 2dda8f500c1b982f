// The body of the controller service's real-time loop (firmware/service.hpp,
// controller_service::loop_body) allocates nothing on its thread, as seen by
// the malloc-level guard (support/alloc_counter.hpp): the bounded wait (in
// ppoll, or the busy-poll of --rt-poll spin), the controller step of every sensor message it brings, the
// answer, the test record's blocks, commands latched at the step boundary and
// their events handed back. A plant plays in another thread over the real udpm
// provider (the test runs in the private network namespace); the housekeeping
// thread meanwhile validates the command, acknowledges it and sends heartbeats,
// and may allocate. Allocations are counted around loop_body() calls only,
// after warm-up: set-up and the test's own bookkeeping are not the loop's.
//
// Not on memq://: an LCM memq instance hears only itself, so a service on it
// has no plant to answer, and the memq provider copies every message into a
// fresh heap block (tests/bus/test_lockstep_allocations.cpp pins that down).
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "bus/contract.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/lockstep.hpp"
#include "bus/udp_bus.hpp"
#include "firmware/service.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/phase_sensors_t.hpp"
#include "support/alloc_counter.hpp"
#include "support/lcm_samples.hpp"

namespace relayrig::firmware {
namespace {

constexpr const char* kUrl = "udpm://239.255.76.67:7667?ttl=0";
// The plant's sensors and actuation: the bus's port + 1 (bus::realtime_channels_url).
constexpr const char* kRealtimeChannelsUrl = "udpm://239.255.76.67:7668?ttl=0";
constexpr int kWarmupBodies = 500;
constexpr int kMeasuredBodies = 5000;

struct loop_outcome {
  std::int64_t allocations = -1;
  std::int64_t measured_steps = 0;          // controller steps inside the measurement
  std::int64_t measured_record_blocks = 0;  // record blocks published inside it
  service_summary summary;
  std::int64_t plant_answers = 0;
  bool acknowledged = false;
};

// A plant in its own thread: phase sensors, one in flight, each answer awaited
// (bounded), until told to stop or the controller stays silent.
class plant_thread {
 public:
  plant_thread(const std::string& rig, const char* url)
      : thread_([this, rig, url] {
          namespace ch = bus::channel_name;
          bus::lcm_bus lcm(url);
          bus::lockstep_plant_link<phase_sensors_t, phase_actuation_t> link(lcm, bus::channel(rig, ch::kSensors),
                                                                            bus::channel(rig, ch::kActuation),
                                                                            {std::chrono::milliseconds(20), 50});
          phase_sensors_t s{};
          s.dc_link_v = 270.0;
          phase_actuation_t a{};
          for (std::int64_t k = 0; k < 200000 && !stop_.load(); ++k) {
            s.step = k;
            s.phase_current_a[0] = 0.01 * static_cast<double>(k % 13);
            s.rotor_angle_rad = 1e-3 * static_cast<double>(k % 6283);
            link.publish(s);
            if (link.wait_for_answer(k, a) != bus::wait_status::answered) break;
            answers_.store(link.stats().answers);
          }
        }) {}
  ~plant_thread() {
    stop_ = true;
    thread_.join();
  }
  std::int64_t answers() const { return answers_.load(); }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<std::int64_t> answers_{0};
  std::thread thread_;
};

loop_outcome run_loop_bodies(bool realtime_plant, const std::string& rig, const std::string& rt_poll = "block") {
  std::atomic<bool> stop{false};
  service_options o;
  o.rig_id = rig;
  o.lcm_url = kUrl;
  o.realtime_plant = realtime_plant;
  o.rt_poll = rt_poll;
  controller_service service(o, stop);
  EXPECT_EQ(service.on_udp(), realtime_plant);
  service.start_housekeeping();
  loop_outcome out;
  {
    EXPECT_EQ(bus::realtime_channels_url(kUrl), kRealtimeChannelsUrl);
    plant_thread plant(rig, kRealtimeChannelsUrl);
    for (int i = 0; i < kWarmupBodies; ++i) service.loop_body();

    // A relay test with its record crosses into the loop while it is measured:
    // validated and acknowledged by the housekeeping thread, latched by the loop.
    bus::lcm_bus orchestrator(kUrl);
    orchestrator.subscribe<ctrl_ack_t>(bus::channel(rig, bus::channel_name::kCtrlAck),
                                       [&](const ctrl_ack_t& ack, const bus::message_info&) {
                                         out.acknowledged |= ack.request_id == 17 && ack.accepted;
                                       });
    ctrl_command_t relay = testing::sample<ctrl_command_t>();
    relay.loop = ctrl_command_t::LOOP_CURRENT_D;
    relay.record_samples = 2000;
    orchestrator.publish(bus::channel(rig, bus::channel_name::kCtrlCommand), relay);

    const service_summary before = service.summary();
    {
      testing::allocation_scope scope;
      for (int i = 0; i < kMeasuredBodies; ++i) service.loop_body();
      out.allocations = scope.count();
    }
    const service_summary after = service.summary();
    out.measured_steps = after.steps - before.steps;
    out.measured_record_blocks = after.record_blocks - before.record_blocks;
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    while (!out.acknowledged && std::chrono::steady_clock::now() < give_up) {
      service.loop_body();
      orchestrator.wait(std::chrono::microseconds(0));
    }
    out.plant_answers = plant.answers();
  }
  service.stop_housekeeping();
  out.summary = service.summary();
  return out;
}

TEST(ControllerServiceLoop, LockstepBodyOverLiblcmAllocatesNothing) {
  const auto r = run_loop_bodies(false, "svc-alloc-ls");
  EXPECT_EQ(r.summary.transport, "lcm");
  EXPECT_TRUE(r.acknowledged);
  EXPECT_GT(r.measured_steps, 0);          // the measured bodies stepped the controller
  EXPECT_GT(r.measured_record_blocks, 0);  // and published the relay test's record
  EXPECT_GT(r.plant_answers, 0);
  EXPECT_EQ(r.allocations, 0);
}

// A realtime loop over the UDP transport: stepped, recorded, answered, acknowledged, and no allocation.
void expect_realtime_loop_allocates_nothing(const loop_outcome& r) {
  EXPECT_EQ(r.summary.transport, "udp");
  EXPECT_TRUE(r.acknowledged);
  EXPECT_GT(r.measured_steps, 0);
  EXPECT_GT(r.measured_record_blocks, 0);
  EXPECT_GT(r.plant_answers, 0);
  EXPECT_EQ(r.allocations, 0);
}

TEST(ControllerServiceLoop, RealtimeBodyOverTheUdpTransportAllocatesNothing) {
  expect_realtime_loop_allocates_nothing(run_loop_bodies(true, "svc-alloc-rt"));
}

// The same with the busy-poll of a controller on a CPU of its own (the plant
// thread here sends when answered, not on a schedule: the spin then waits).
TEST(ControllerServiceLoop, RealtimeBodyThatBusyPollsAllocatesNothing) {
  expect_realtime_loop_allocates_nothing(run_loop_bodies(true, "svc-alloc-rts", "spin"));
}

}  // namespace
}  // namespace relayrig::firmware
