// Injected faults across processes: plantsim and the emulated controller
// (`rig ctrl`) as separate processes on the real UDP multicast bus (in the
// private network namespace of ./rig.sh test), this test as the orchestrator
// publishing scenarios and controller commands. Times are plant steps read from
// the plant's own record (trip_cause, effective_step), never wall-clock
// measurements; every wait is bounded.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "bus/contract.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/scenario_json.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "support/bus_wait.hpp"
#include "support/child_process.hpp"

#include <nlohmann/json.hpp>

namespace relayrig {
namespace {

using namespace std::chrono_literals;
using clock_type = std::chrono::steady_clock;

// plantsim (ema-pmsm-10pp, lockstep or realtime) and rig ctrl for one rig id,
// and the orchestrator's end of the bus.
std::vector<std::string> ctrl_args(const std::string& rig, const std::string& url, bool realtime) {
  std::vector<std::string> a{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url, "--idle-exit", "5"};
  // SCHED_OTHER and no pinning: a test must not take its neighbours' CPUs (docs/realtime.md, "Defaults").
  if (realtime) a.insert(a.end(), {"--realtime", "--rt-priority", "0", "--rt-cpu", "-1"});
  return a;
}

std::vector<std::string> plant_args(const std::string& rig, const std::string& url, const std::string& mode) {
  std::vector<std::string> a{RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig, "--mode", mode,
                             "--lcm-url", url};
  if (mode == "realtime") a.insert(a.end(), {"--rt-priority", "0", "--rt-cpu", "-1"});
  return a;
}

class rig_under_test {
 public:
  explicit rig_under_test(const std::string& name, const std::string& mode = "lockstep")
      : rig_(testing::unique_rig_id(name)),
        url_(testing::test_lcm_url()),
        ctrl_(ctrl_args(rig_, url_, mode == "realtime")),
        plant_(plant_args(rig_, url_, mode)),
        lcm_(url_) {
    namespace ch = bus::channel_name;
    lcm_.subscribe<plant_status_t>(bus::channel(rig_, ch::kPlantStatus),
                                   [this](const plant_status_t& s, const bus::message_info&) { status = s; });
    lcm_.subscribe<ctrl_ack_t>(bus::channel(rig_, ch::kCtrlAck), [this](const ctrl_ack_t& a, const bus::message_info&) {
      if (a.request_id == awaited_ack_) ack = a;
    });
  }
  ~rig_under_test() {
    plant_.terminate();
    ctrl_.terminate();
    EXPECT_EQ(plant_.wait(10s), 0);
    ctrl_.wait(10s);
  }

  // Listens until pred() holds, at most `timeout`; true if it held.
  template <class Pred>
  bool wait_for(Pred pred, std::chrono::milliseconds timeout) {
    return testing::listen_until(lcm_, pred, timeout);
  }

  // Publishes a scenario (again every 250 ms, for a plant still starting) until
  // a status answers it.
  bool scenario(scenario_t s) {
    s.request_id = ++request_;
    for (int n = 0; n < 40; ++n) {
      lcm_.publish(bus::channel(rig_, bus::channel_name::kScenario), s);
      if (wait_for([&] { return status.last_request_id == s.request_id; }, 250ms)) return true;
    }
    return false;
  }

  // Publishes a controller command until it is acknowledged.
  std::optional<ctrl_ack_t> command(ctrl_command_t c) {
    c.request_id = ++request_;
    awaited_ack_ = c.request_id;
    ack.reset();
    for (int n = 0; n < 20; ++n) {
      lcm_.publish(bus::channel(rig_, bus::channel_name::kCtrlCommand), c);
      if (wait_for([&] { return ack.has_value(); }, 250ms)) return ack;
    }
    return std::nullopt;
  }

  std::int64_t last_request() const { return request_; }

  plant_status_t status{};
  std::optional<ctrl_ack_t> ack;

 private:
  std::string rig_, url_;
  testing::child_process ctrl_, plant_;
  bus::lcm_bus lcm_;
  std::int64_t request_ = 1000;
  std::int64_t awaited_ack_ = -1;
};

scenario_t at_rest(const nlohmann::json& faults = nlohmann::json::array()) {
  return bus::scenario_from_json({{"rotor_locked", true}, {"faults", faults}});
}

// A d-axis current step of `amplitude_a` on the locked rotor with the gains of
// the current loop 500/(s + 250) at 80 us (issue 10's example).
ctrl_command_t d_step(double amplitude_a) {
  ctrl_command_t c{};
  c.mode = ctrl_command_t::MODE_STEP;
  c.loop = ctrl_command_t::LOOP_CURRENT_D;
  c.current_kp = 4.07;
  c.current_ki = 3501.3;
  c.current_limit_a = 40;
  c.voltage_limit_v = 150;
  c.step_amplitude = amplitude_a;
  c.lease_s = 5;
  return c;
}

ctrl_command_t disabled() {
  ctrl_command_t c = d_step(0);
  c.mode = ctrl_command_t::MODE_DISABLED;
  return c;
}

// "... at step 5593 (t = 0.447440 s)" -> 5593; -1 if absent.
std::int64_t trip_step(const std::string& cause) {
  const auto at = cause.find("at step ");
  return at == std::string::npos ? -1 : std::stoll(cause.substr(at + 8));
}

TEST(FaultsOverBus, HalfGainOnTheCurrentSensorsTripsOverCurrentWithin10msOfAn18ADStep) {
  rig_under_test rig("fault-gain");
  // Without the fault the 18 A step settles below the 30 A trip level: 50 ms of plant time, no fault.
  ASSERT_TRUE(rig.scenario(at_rest()));
  const auto clean = rig.command(d_step(18.0));
  ASSERT_TRUE(clean && clean->accepted) << (clean ? clean->reason : "no acknowledgement");
  const std::int64_t clean_from = clean->effective_step;
  ASSERT_TRUE(rig.wait_for([&] { return rig.status.step > clean_from + 625 || rig.status.fault_flags != 0; }, 10s));
  EXPECT_EQ(rig.status.fault_flags, 0) << rig.status.trip_cause;
  ASSERT_TRUE(rig.command(disabled()));

  // With it the controller sees half the current and drives the true current towards 36 A.
  ASSERT_TRUE(rig.scenario(
      at_rest(nlohmann::json::parse(R"([{"kind": "sensor_gain", "signal": "currents", "value": 0.5, "at_s": 0.0}])"))));
  EXPECT_EQ(rig.status.scenario_refusal, "");
  EXPECT_EQ(rig.status.faults_request_id, rig.last_request());
  EXPECT_EQ(rig.status.num_faults, 1);
  EXPECT_GE(rig.status.fault_active_step[0], 0);
  EXPECT_NE(rig.status.injected_faults.find("fault 0 sensor_gain currents 0.5 at step "), std::string::npos)
      << rig.status.injected_faults;
  const auto faulty = rig.command(d_step(18.0));
  ASSERT_TRUE(faulty && faulty->accepted);
  ASSERT_TRUE(rig.wait_for([&] { return (rig.status.fault_flags & bus::kFaultOverCurrent) != 0; }, 10s))
      << "step " << rig.status.step << ", faults " << rig.status.fault_flags;
  const std::int64_t tripped = trip_step(rig.status.trip_cause);
  ASSERT_GE(tripped, faulty->effective_step) << rig.status.trip_cause;
  // 10 ms is 125 periods of 80 us.
  EXPECT_LE(tripped - faulty->effective_step, 125) << rig.status.trip_cause;
  RecordProperty("trip_periods_after_step", static_cast<int>(tripped - faulty->effective_step));
  std::printf("over-current %lld periods (%.2f ms) after the 18 A step: %s\n",
              static_cast<long long>(tripped - faulty->effective_step),
              static_cast<double>(tripped - faulty->effective_step) * 0.08, rig.status.trip_cause.c_str());
  EXPECT_EQ(rig.status.trip_cause.rfind("over-current: phase current", 0), 0u) << rig.status.trip_cause;
  rig.command(disabled());
}

TEST(FaultsOverBus, ASilentControllerTripsTheWatchdog) {
  rig_under_test rig("fault-silent");
  scenario_t s = at_rest(nlohmann::json::parse(R"([{"kind": "controller_silent", "at_s": 0.01}])"));
  s.lockstep_timeout_us = 5000;  // 10 x 5 ms: the watchdog acts within 50 ms of wall time
  s.watchdog_timeouts = 10;
  ASSERT_TRUE(rig.scenario(s));
  ASSERT_TRUE(rig.wait_for([&] { return (rig.status.fault_flags & bus::kFaultWatchdog) != 0; }, 10s))
      << "step " << rig.status.step;
  EXPECT_EQ(rig.status.trip_cause.rfind("watchdog: controller silent", 0), 0u) << rig.status.trip_cause;
  const std::int64_t silent_from = rig.status.fault_active_step[0];
  ASSERT_GE(silent_from, 0);
  EXPECT_NEAR(rig.status.fault_active_time_s[0], static_cast<double>(silent_from) * 80e-6, 1e-9);
  // The first answer it ignores is the one the plant waits for next: it trips there.
  EXPECT_GE(trip_step(rig.status.trip_cause), silent_from);
  EXPECT_LE(trip_step(rig.status.trip_cause), silent_from + 2) << rig.status.trip_cause;
  EXPECT_NE(rig.status.injected_faults.find("fault 0 controller_silent at step " + std::to_string(silent_from)),
            std::string::npos)
      << rig.status.injected_faults;
  EXPECT_GE(rig.status.lockstep_timeouts, 10);
  std::printf("%s; %s\n", rig.status.injected_faults.c_str(), rig.status.trip_cause.c_str());
}

// In realtime the plant does not wait for answers: its watchdog counts the
// periods in which none was taken in, and trips after --rt-watchdog-s (default
// 0.1 s = 1250 periods of 80 us), counted in plant periods (a stalled period is
// skipped, never stepped), so the wall clock's stalls do not move it.
TEST(FaultsOverBus, ASilentControllerTripsTheRealtimeWatchdogAfterItsTime) {
  rig_under_test rig("fault-silent-rt", "realtime");
  scenario_t s = at_rest(nlohmann::json::parse(R"([{"kind": "controller_silent", "at_s": 0.01}])"));
  s.mode = scenario_t::MODE_REALTIME;
  ASSERT_TRUE(rig.scenario(s));
  ASSERT_TRUE(rig.wait_for([&] { return (rig.status.fault_flags & bus::kFaultWatchdog) != 0; }, 10s))
      << "step " << rig.status.step;
  EXPECT_EQ(rig.status.trip_cause.rfind("watchdog: controller silent", 0), 0u) << rig.status.trip_cause;
  EXPECT_FALSE(rig.status.inverter_enabled);
  const std::int64_t silent_from = rig.status.fault_active_step[0];
  ASSERT_GE(silent_from, 0);
  // The watchdog counts from the last answer taken in: 1250 periods after it.
  // No answer is taken in after the silence begins (+2: the answers already in
  // flight), so it trips at most 1252 periods after; the last answer may have
  // come some periods before the silence from a controller that ran late on a
  // loaded host (7 periods seen beside other tests, SCHED_OTHER): at least
  // 1250 - 125 (10 ms), else it tripped for a reason other than the silence.
  const std::int64_t tripped = trip_step(rig.status.trip_cause);
  EXPECT_GE(tripped, silent_from + 1250 - 125) << rig.status.trip_cause;
  EXPECT_LE(tripped, silent_from + 1250 + 2) << rig.status.trip_cause;
  std::printf("%s; %s\n", rig.status.injected_faults.c_str(), rig.status.trip_cause.c_str());
}

TEST(FaultsOverBus, ARefusedScenarioIsAnsweredWithItsReasonAndAppliesNothing) {
  rig_under_test rig("fault-refused");
  scenario_t free_rotor = at_rest();
  free_rotor.rotor_locked = 0;
  ASSERT_TRUE(rig.scenario(free_rotor));
  const std::int64_t accepted = rig.last_request();
  // Fault 0 would spin the rotor up (0.5 N m on 0.5e-3 kg m^2); fault 1 is out of range.
  scenario_t bad = free_rotor;
  bad.reset = 0;
  bad.num_faults = 2;
  bad.faults[0].kind = scenario_fault_t::KIND_LOAD_TORQUE_STEP;
  bad.faults[0].value = 0.5;
  bad.faults[1].kind = scenario_fault_t::KIND_MESSAGE_DROP;
  bad.faults[1].value = 1.5;
  ASSERT_TRUE(rig.scenario(bad));
  EXPECT_EQ(rig.status.scenario_refusal, "faults[1].value: expected a probability in [0, 1] for message_drop, got 1.5");
  EXPECT_EQ(rig.status.faults_request_id, accepted);
  EXPECT_EQ(rig.status.num_faults, 0);
  // 0.1 s of plant time later the rotor is still at rest: the torque step was not applied.
  const std::int64_t from = rig.status.step;
  ASSERT_TRUE(rig.wait_for([&] { return rig.status.step > from + 1250; }, 10s));
  EXPECT_EQ(rig.status.speed_rad_s, 0.0);
  EXPECT_EQ(rig.status.scenario_refusal, "faults[1].value: expected a probability in [0, 1] for message_drop, got 1.5");
  // The next scenario that passes is answered without a refusal.
  ASSERT_TRUE(rig.scenario(free_rotor));
  EXPECT_EQ(rig.status.scenario_refusal, "");
}

}  // namespace
}  // namespace relayrig
