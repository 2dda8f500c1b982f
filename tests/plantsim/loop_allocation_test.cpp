// The body of the plant process's lockstep loop allocates nothing on its
// thread, as seen by the malloc-level guard (support/alloc_counter.hpp): the
// bounded wait, the executive's step, the step boundary (scenario commands
// latched from the housekeeping thread, reports handed back) and the next
// sensors. The emulated controller answers from another thread of this
// process over the real udpm provider (the test runs in the private network
// namespace); the housekeeping thread meanwhile publishes status, heartbeat
// and ground truth, and may allocate. The scenarios inject faults of every kind
// the plant takes that keep the loop going (sensor faults, duplicated and late
// messages, an open phase, a DC-link sag, a condition that is evaluated every
// step), so that their path is measured too.
// The same for the realtime loop's period
// (the sleep to its deadline, the drain of its own UDP socket, the step) against
// the controller service in realtime on the same transport (bus/udp_bus.hpp).
#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "bus/contract.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/scenario_json.hpp"
#include "firmware/service.hpp"
#include "plantsim/presets.hpp"
#include "plantsim/run.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "support/alloc_counter.hpp"

namespace relayrig::plantsim {
namespace {

constexpr const char* kUrl = "udpm://239.255.76.67:7667?ttl=0";

// Steps on after `s` was sent, re-sending now and then, until
// the plant's status reports it applied (bounded: 5 s). A datagram can be lost
// on a loaded machine; a campaign re-sends the same way.
template <class Step>
std::int64_t until_applied(bus::lcm_bus& orchestrator, const std::string& rig_id, scenario_t s, Step step) {
  const std::string scenario_channel = bus::channel(rig_id, bus::channel_name::kScenario);
  std::int64_t last_applied = 0;
  orchestrator.subscribe<plant_status_t>(bus::channel(rig_id, bus::channel_name::kPlantStatus),
                                         [&](const plant_status_t& st, const bus::message_info&) {
                                           last_applied = st.last_request_id;
                                         });
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  for (int n = 0; last_applied != s.request_id && std::chrono::steady_clock::now() < give_up; ++n) {
    if (n % 200 == 199) orchestrator.publish(scenario_channel, s);
    step();
    orchestrator.wait(std::chrono::microseconds(0));
  }
  return last_applied;
}

// `transport`: the lockstep's channels on liblcm or on sockets of their own
// (--lockstep-transport udp, what the local rigs of rig tune and rig accept use).
void expect_loop_body_allocates_nothing(const std::string& preset, const std::string& rig_id, const char* faults_json,
                                        const std::string& transport = "lcm") {
  std::atomic<bool> stop{false};
  firmware::service_options ctrl;
  ctrl.rig_id = rig_id;
  ctrl.lcm_url = kUrl;
  ctrl.lockstep_transport = transport;
  std::thread controller([&] { firmware::run_service(ctrl, stop); });

  run_options o;
  o.config = load_preset(preset);
  o.rig_id = rig_id;
  o.lcm_url = kUrl;
  o.timeout_us = 200000;  // a generous bound: this test is about allocations, not speed
  o.lockstep_transport = transport;
  std::ostringstream log;  // what the plant process logs (it should log nothing in lockstep)
  spdlog::set_default_logger(
      std::make_shared<spdlog::logger>("plantsim", std::make_shared<spdlog::sinks::ostream_sink_mt>(log)));
  plant_process plant(o);
  EXPECT_EQ(plant.channels_on_udp(), transport == "udp");
  plant.start_housekeeping();
  plant.begin_lockstep();
  for (int k = 0; k < 2000; ++k) plant.lockstep_step();  // warm: every lazy first use done

  bus::lcm_bus orchestrator(kUrl);
  const std::string scenario_channel = bus::channel(rig_id, bus::channel_name::kScenario);
  scenario_t s{};
  s.mode = scenario_t::MODE_LOCKSTEP;
  s.load_resistance_ohm = 10.0;
  bus::set_faults_from_json(s, nlohmann::json::parse(faults_json));
  testing::allocation_scope scope;
  for (int k = 0; k < 20000; ++k) {
    if (k % 5000 == 0) {  // scenario commands cross into the loop at step boundaries
      s.request_id = k + 1;
      s.reset = k == 10000 ? 1 : 0;
      orchestrator.publish(scenario_channel, s);  // fixed-size: no allocation either
    }
    plant.lockstep_step();
  }
  const std::int64_t allocations = scope.count();
  // The scenarios did cross: the housekeeping thread reports the last one
  // applied. (A datagram can be lost on a loaded machine: re-send the last one,
  // as a campaign does, stepping on meanwhile outside the measurement.)
  std::int64_t last_applied = 0;
  plant_status_t status{};
  orchestrator.subscribe<plant_status_t>(bus::channel(rig_id, bus::channel_name::kPlantStatus),
                                         [&](const plant_status_t& st, const bus::message_info&) {
                                           last_applied = st.last_request_id;
                                           status = st;
                                         });
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  for (int n = 0; last_applied != 15001 && std::chrono::steady_clock::now() < give_up; ++n) {
    if (n % 200 == 199) orchestrator.publish(scenario_channel, s);
    plant.lockstep_step();
    orchestrator.wait(std::chrono::microseconds(0));
  }
  EXPECT_EQ(last_applied, 15001);
  // ... applied with its faults, every one without a delay or condition active at once (the
  // delayed one became active after the earlier scenarios, within the measurement).
  EXPECT_EQ(status.scenario_refusal, "");
  EXPECT_EQ(status.num_faults, s.num_faults);
  for (int i = 0; i < s.num_faults; ++i) {
    if (s.faults[i].at_s == 0 && s.faults[i].when == scenario_fault_t::WHEN_ARMED) {
      EXPECT_GE(status.fault_active_step[i], 0) << "fault " << i;
    }
  }
  plant.end_lockstep();
  plant.stop_housekeeping();
  stop = true;
  controller.join();
  EXPECT_GE(plant.steps_done(), 22000);
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(log.str(), "");
}

TEST(PlantLoopAllocations, DrivePresetRealtimePeriodOverTheUdpTransportAllocatesNothing) {
  const std::string rig_id = "alloc-rt";
  std::atomic<bool> stop{false};
  firmware::service_options ctrl;
  ctrl.rig_id = rig_id;
  ctrl.lcm_url = kUrl;
  ctrl.realtime_plant = true;  // the controller busy-polls its own socket too
  std::thread controller([&] { firmware::run_service(ctrl, stop); });

  run_options o;
  o.config = load_preset("ema-pmsm-10pp");
  o.rig_id = rig_id;
  o.lcm_url = kUrl;
  o.realtime = true;
  std::ostringstream log;
  spdlog::set_default_logger(
      std::make_shared<spdlog::logger>("plantsim", std::make_shared<spdlog::sinks::ostream_sink_mt>(log)));
  plant_process plant(o);
  EXPECT_TRUE(plant.channels_on_udp());
  plant.start_housekeeping();
  plant.begin_realtime();  // thread set-up: may warn, before the periods
  const std::string setup_log = log.str();
  for (int k = 0; k < 2500; ++k) plant.realtime_period();  // warm: 0.2 s

  bus::lcm_bus orchestrator(kUrl);
  const std::string scenario_channel = bus::channel(rig_id, bus::channel_name::kScenario);
  scenario_t s{};
  s.mode = scenario_t::MODE_REALTIME;
  s.load_resistance_ohm = 10.0;
  testing::allocation_scope scope;
  for (int k = 0; k < 10000; ++k) {  // 0.8 s
    if (k % 5000 == 0) {
      s.request_id = k + 1;
      orchestrator.publish(scenario_channel, s);
    }
    plant.realtime_period();
  }
  const std::int64_t allocations = scope.count();
  EXPECT_EQ(until_applied(orchestrator, rig_id, s, [&] { plant.realtime_period(); }), 5001);
  plant.stop_housekeeping();
  stop = true;
  controller.join();
  const auto summary = plant.summary();
  EXPECT_GE(plant.steps_done(), 12500);
  EXPECT_GT(summary["answers_accepted"].get<std::int64_t>(), 0);  // the controller did answer
  EXPECT_EQ(summary["realtime"]["setup"]["transport"], "udp");
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(log.str(), setup_log);  // nothing logged by the periods
}

TEST(PlantLoopAllocations, DrivePresetLockstepBodyAllocatesNothing) {
  expect_loop_body_allocates_nothing("ema-pmsm-10pp", "alloc-pmsm", R"([
    {"kind": "sensor_gain", "signal": "ia", "value": 1.01},
    {"kind": "sensor_offset", "signal": "vdc", "value": 0.5},
    {"kind": "sensor_noise", "signal": "currents", "value": 0.01},
    {"kind": "sensor_stuck", "signal": "ib", "value": 0.0, "at_s": 0.01},
    {"kind": "message_duplicate", "value": 0.05},
    {"kind": "message_latency", "value": 2},
    {"kind": "open_phase", "signal": "ic"},
    {"kind": "dc_link_step", "value": -5},
    {"kind": "load_torque_step", "value": 0.01},
    {"kind": "sensor_noise", "signal": "angle", "value": 0.001, "when": {"speed_above_rad_s": 100000}}])");
}

TEST(PlantLoopAllocations, DrivePresetLockstepOnItsOwnSocketsAllocatesNothing) {
  expect_loop_body_allocates_nothing("ema-pmsm-10pp", "alloc-pmsm-udp", R"([
    {"kind": "sensor_noise", "signal": "currents", "value": 0.01},
    {"kind": "message_duplicate", "value": 0.05},
    {"kind": "message_latency", "value": 2}])", "udp");
}

TEST(PlantLoopAllocations, FirstOrderPresetLockstepBodyAllocatesNothing) {
  expect_loop_body_allocates_nothing("seed1-first-order", "alloc-fo", R"([
    {"kind": "message_duplicate", "value": 0.05},
    {"kind": "message_latency", "value": 2},
    {"kind": "message_drop", "value": 0.0}])");
}

}  // namespace
}  // namespace relayrig::plantsim
