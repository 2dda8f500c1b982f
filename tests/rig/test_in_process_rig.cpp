// The in-process rig as a library (rig/in_process_rig.hpp), under the
// sanitizers with the rest of test_rig: a campaign through run_campaign on an
// in-process endpoint, the messages it answers as plantsim and rig ctrl do, and
// what it refuses. The CLI's end-to-end cases are in test_in_process.cpp.
#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <stdexcept>

#include "plantsim/presets.hpp"
#include "rig/campaign.hpp"
#include "rig/in_process_rig.hpp"
#include "rig/rig_link.hpp"
#include "relayrig/scenario_fault_t.hpp"

namespace relayrig::rig {
namespace {

std::shared_ptr<in_process_rigs> one_rig(const std::string& preset, const std::string& id = "ip-0") {
  auto rigs = std::make_shared<in_process_rigs>();
  rigs->add(id, plantsim::load_preset(preset));
  return rigs;
}

// Seed 1 Table 1's first row (tau = 80 us): period 16 samples, and the rig left off.
TEST(InProcessRig, ACampaignOnTheFirstOrderPresetGivesSeed1Table1sFirstRowAndLeavesItOff) {
  const auto rigs = one_rig("seed1-first-order");
  campaign_request req;
  req.rig_id = "ip-0";
  req.delays_samples = {1};
  req.phase_margins_deg = {60.0};
  req.relay_amplitude = 5.0;
  const std::atomic<bool> stop{false};
  const campaign_outcome out = run_campaign(req, rig_endpoint(rigs), nullptr, campaign_observer{}, stop);
  ASSERT_EQ(out.status, "finished") << out.error;
  ASSERT_EQ(out.points.size(), 1u);
  EXPECT_EQ(out.points[0]["period_samples"].get<double>(), 16.0);
  EXPECT_NEAR(out.points[0]["designs"][0]["achieved_phase_margin_deg"].get<double>(), 60.0, 0.5);
  EXPECT_EQ(out.de_energised["acknowledged"], true);
  EXPECT_EQ(out.de_energised["inverter_off"], true);
  EXPECT_GT(rigs->find("ip-0")->steps(), 3000);  // the relay record and the step were stepped here
}

// A refused scenario is answered with the plantsim's reason and nothing of it applied;
// a refused command with the firmware's.
TEST(InProcessRig, RefusalsComeBackAsPlantsimAndTheFirmwareSayThem) {
  const auto rigs = one_rig("ema-pmsm-10pp");
  in_process_rig& rig = *rigs->find("ip-0");
  in_process_port port(rig);
  plant_status_t status{};
  ctrl_ack_t ack{};
  port.subscribe<plant_status_t>(bus::channel("ip-0", bus::channel_name::kPlantStatus),
                                 [&](const plant_status_t& s, const bus::message_info&) { status = s; });
  port.subscribe<ctrl_ack_t>(bus::channel("ip-0", bus::channel_name::kCtrlAck),
                             [&](const ctrl_ack_t& a, const bus::message_info&) { ack = a; });
  scenario_t s{};
  s.request_id = 7;
  s.reset = 1;
  s.num_faults = 100;  // beyond the message's 16 slots
  port.publish("", s);
  port.wait(std::chrono::milliseconds(10));
  EXPECT_EQ(status.last_request_id, 7);
  EXPECT_EQ(status.scenario_refusal.rfind("num_faults:", 0), 0u) << status.scenario_refusal;
  ctrl_command_t c = firmware::initial_command();
  c.request_id = 8;
  c.mode = ctrl_command_t::MODE_RELAY;
  c.relay_amplitude = -1.0;
  port.publish("", c);
  port.wait(std::chrono::milliseconds(10));
  EXPECT_EQ(ack.request_id, 8);
  EXPECT_FALSE(ack.accepted);
  EXPECT_NE(ack.reason.find("relay_amplitude"), std::string::npos) << ack.reason;
}

// Injected message faults in plant time: half the datagrams dropped each way
// only costs re-sends (no trip, the loop runs on); a silent controller trips
// the watchdog at the first answer it owes, with the inverter off.
TEST(InProcessRig, MessageFaultsActInPlantTimeAsLockstepOverTheBusDoes) {
  for (const bool silent : {false, true}) {
    const auto rigs = one_rig("ema-pmsm-10pp");
    in_process_rig& rig = *rigs->find("ip-0");
    in_process_port port(rig);
    plant_status_t status{};
    port.subscribe<plant_status_t>(bus::channel("ip-0", bus::channel_name::kPlantStatus),
                                   [&](const plant_status_t& s, const bus::message_info&) { status = s; });
    scenario_t s{};
    s.request_id = 1;
    s.reset = 1;
    s.rotor_locked = 1;
    s.num_faults = 1;
    s.faults[0].kind = silent ? scenario_fault_t::KIND_CONTROLLER_SILENT : scenario_fault_t::KIND_MESSAGE_DROP;
    s.faults[0].value = silent ? 0.0 : 0.5;
    s.faults[0].when = scenario_fault_t::WHEN_ARMED;
    port.publish("", s);
    ctrl_command_t c = firmware::initial_command();
    c.request_id = 2;
    c.loop = ctrl_command_t::LOOP_CURRENT_D;
    c.mode = ctrl_command_t::MODE_CLOSED_LOOP;
    c.current_kp = 4.0;
    c.current_ki = 1000.0;
    c.reference = 2.0;
    c.current_limit_a = 20.0;
    c.voltage_limit_v = 200.0;
    port.publish("", c);
    for (int i = 0; i < 40; ++i) port.wait(std::chrono::milliseconds(10));  // 40 status periods: 0.4 s of plant time
    ASSERT_EQ(status.last_request_id, 1) << status.scenario_refusal;
    ASSERT_TRUE(status.scenario_refusal.empty()) << status.scenario_refusal;
    if (silent) {
      EXPECT_EQ(status.fault_flags & bus::kFaultWatchdog, bus::kFaultWatchdog) << status.trip_cause;
      EXPECT_EQ(status.inverter_enabled, 0);
      EXPECT_EQ(rig.watchdog_trips(), 1);
    } else {
      EXPECT_EQ(status.fault_flags, 0) << status.trip_cause;
      EXPECT_EQ(status.inverter_enabled, 1);
      EXPECT_EQ(rig.watchdog_trips(), 0);
    }
  }
}

TEST(InProcessRig, AnUnknownRigIdOrATakenOneIsRefusedNamingIt) {
  const auto rigs = one_rig("seed1-first-order");
  EXPECT_THROW(rigs->add("ip-0", plantsim::load_preset("seed1-first-order")), std::invalid_argument);
  campaign_observer obs;
  const std::atomic<bool> stop{false};
  try {
    rig_link link(rig_endpoint(rigs), "ip-9", obs, stop, nullptr);
    FAIL() << "no such rig, yet a link";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'ip-9'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace relayrig::rig
