// Fail safe (issue 9): plantsim (the PMSM preset on a 270 V link), the emulated
// controller and `rig tune` as separate processes on the real UDP multicast bus.
// Every kill point is chosen by an event this test hears on the bus (the first
// block of the relay test's record, the plant's status), never by a sleep; every
// wait is bounded. The latencies the issue asks for (inverter off within 1 s of
// a SIGINT, within the lease of a SIGKILL; a fault ending the campaign within
// 1 s) are checked against those bounds, which are 5-10 times what the rig
// needs on an idle machine (a 10 ms polling period, a 100 ms status period).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <optional>

#include "bus/contract.hpp"
#include "bus/lcm_bus.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"
#include "support/bus_wait.hpp"
#include "support/child_process.hpp"
#include "web/socket_client.hpp"

namespace relayrig {
namespace {

using namespace std::chrono_literals;
using clock_type = std::chrono::steady_clock;
using json = nlohmann::json;

// What the test hears of a rig: the plant's status, the record, the
// controller's acknowledgements and the campaign's events.
class rig_observer {
 public:
  rig_observer(const std::string& url, const std::string& rig) : lcm_(url) {
    namespace ch = bus::channel_name;
    lcm_.subscribe<plant_status_t>(bus::channel(rig, ch::kPlantStatus), [this](const plant_status_t& s, const bus::message_info&) {
      status = s;
      ++statuses;
      if (s.inverter_enabled) inverter_was_on = true;
      if (s.last_request_id != 0) scenario_seen = true;
      if (s.fault_flags != 0 && !fault_seen_at) fault_seen_at = clock_type::now();
    });
    lcm_.subscribe<test_record_t>(bus::channel(rig, ch::kTestRecord),
                                  [this](const test_record_t&, const bus::message_info&) { ++record_blocks; });
    lcm_.subscribe<ctrl_ack_t>(bus::channel(rig, ch::kCtrlAck), [this](const ctrl_ack_t& a, const bus::message_info&) {
      if (!a.accepted && a.reason.rfind("lease:", 0) == 0) lease_lapse = a.reason;
    });
    lcm_.subscribe<tuning_event_t>(bus::channel(rig, ch::kEvents), [this](const tuning_event_t& e, const bus::message_info&) {
      if (e.kind == "campaign_finished" && !campaign_finished_at) campaign_finished_at = clock_type::now();
    });
  }

  // Listens until pred() holds, at most `timeout`; true if it held.
  template <class Pred>
  bool wait_for(Pred pred, std::chrono::milliseconds timeout) {
    return testing::listen_until(lcm_, pred, timeout);
  }

  plant_status_t status{};
  std::int64_t statuses = 0;
  std::int64_t record_blocks = 0;
  bool inverter_was_on = false;
  bool scenario_seen = false;
  std::optional<clock_type::time_point> fault_seen_at, campaign_finished_at;
  std::string lease_lapse;

 private:
  bus::lcm_bus lcm_;
};

double seconds_between(clock_type::time_point a, clock_type::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

class FailSafe : public ::testing::Test {
 protected:
  static constexpr double kLeaseS = 1.0;
  const std::string rig = testing::unique_rig_id(
      "fs" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()).substr(0, 12));
  const std::string url = testing::test_lcm_url();
  rig_observer bus{url, rig};
  testing::child_process plant{{RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig, "--mode",
                                "lockstep", "--lcm-url", url}};
  testing::child_process ctrl{{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url, "--lease-s", "1"}};

  // rig tune on this rig with extra flags.
  std::vector<std::string> tune(std::vector<std::string> extra) const {
    std::vector<std::string> argv{RELAYRIG_RIG, "tune", "--rig-id", rig, "--lcm-url", url, "--no-validate"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return argv;
  }
  // A relay test on the d axis that outlasts every test here (10^6 samples = 80 s of plant time).
  std::vector<std::string> endless_relay() const {
    return tune({"--loop", "current_d", "--delays", "5", "--relay-amplitude", "20", "--record-samples", "1000000"});
  }
  // Waits for the relay test to be under way: its record streams and the plant's inverter switches.
  void await_relay_running() {
    ASSERT_TRUE(bus.wait_for([&] { return bus.record_blocks > 0 && bus.status.inverter_enabled; }, 15s))
        << "no record block and inverter on within 15 s";
  }
  std::pair<double, nlohmann::json> campaign_after_controller_signal(int signal_number);
  // Waits for the plant's first status after now that reports the inverter off; its latency [s].
  std::optional<double> inverter_off_latency(std::chrono::milliseconds timeout) {
    const auto t0 = clock_type::now();
    const auto seen = bus.statuses;
    if (!bus.wait_for([&] { return bus.statuses > seen && !bus.status.inverter_enabled; }, timeout)) return std::nullopt;
    return seconds_between(t0, clock_type::now());
  }
};

json outcome(const testing::child_process& p) {
  json j = json::parse(p.output(), nullptr, false);
  return j.is_discarded() ? json::object() : j;
}

TEST_F(FailSafe, SigintDuringARelayTestTurnsTheInverterOffWithinOneSecond) {
  testing::child_process campaign(endless_relay());
  await_relay_running();
  campaign.send(SIGINT);
  const auto off = inverter_off_latency(5s);
  ASSERT_TRUE(off) << "the inverter stayed on for 5 s after SIGINT";
  RecordProperty("inverter_off_after_sigint_ms", static_cast<int>(*off * 1000));
  EXPECT_LT(*off, 1.0);
  EXPECT_EQ(campaign.wait(5s), 130);
  const json out = outcome(campaign);
  EXPECT_EQ(out.value("status", ""), "stopped") << campaign.output();
  EXPECT_EQ(out["de_energised"].value("acknowledged", false), true) << out["de_energised"];
  EXPECT_EQ(out["de_energised"].value("inverter_off", false), true) << out["de_energised"];
  EXPECT_TRUE(bus.lease_lapse.empty()) << "disabled by the campaign, not by the lease: " << bus.lease_lapse;
}

TEST_F(FailSafe, SigkillDuringARelayTestEndsItWithinTheControllersLease) {
  testing::child_process campaign(endless_relay());
  await_relay_running();
  campaign.send(SIGKILL);
  const auto off = inverter_off_latency(5s);
  ASSERT_TRUE(off) << "the inverter stayed on for 5 s after the orchestrator died";
  RecordProperty("inverter_off_after_sigkill_ms", static_cast<int>(*off * 1000));
  // The lease runs from the last renewal (<= 100 ms before the kill), plus one status period.
  EXPECT_LT(*off, kLeaseS + 0.5);
  // It was the lease, said in the controller's acknowledgement.
  ASSERT_TRUE(bus.wait_for([&] { return !bus.lease_lapse.empty(); }, 2s));
  EXPECT_NE(bus.lease_lapse.find("disarmed"), std::string::npos) << bus.lease_lapse;
  EXPECT_EQ(bus.status.fault_flags, 0);  // no protection was needed
}

// A 150 V relay with a 9-sample delay drives the d-axis current past the 30 A trip.
TEST_F(FailSafe, OverCurrentTripEndsTheCampaignAtOnceNamingTheProtectionAndItsValue) {
  testing::child_process campaign(
      tune({"--loop", "current_d", "--delays", "9", "--relay-amplitude", "150", "--record-samples", "1000000"}));
  ASSERT_TRUE(bus.wait_for([&] { return bus.fault_seen_at && bus.campaign_finished_at; }, 15s));
  const double ended = seconds_between(*bus.fault_seen_at, *bus.campaign_finished_at);
  RecordProperty("campaign_end_after_trip_ms", static_cast<int>(ended * 1000));
  EXPECT_LT(ended, 1.0);
  EXPECT_EQ(campaign.wait(5s), 1);
  const json out = outcome(campaign);
  EXPECT_EQ(out.value("status", ""), "failed");
  const std::string error = out.value("error", "");
  EXPECT_EQ(error.rfind("over_current: phase current ", 0), 0u) << error;
  EXPECT_NE(error.find(" A > 30 A at step "), std::string::npos) << error;
}

// Sends `signal_number` to the controller during a relay test; returns how long
// the campaign took to end [s] and its outcome.
std::pair<double, json> FailSafe::campaign_after_controller_signal(int signal_number) {
  testing::child_process campaign(endless_relay());
  await_relay_running();
  ctrl.send(signal_number);
  const auto sent = clock_type::now();
  EXPECT_TRUE(bus.wait_for([&] { return bus.campaign_finished_at.has_value(); }, 10s));
  const double ended = bus.campaign_finished_at ? seconds_between(sent, *bus.campaign_finished_at) : 1e9;
  EXPECT_EQ(campaign.wait(5s), 1);
  return {ended, outcome(campaign)};
}

TEST_F(FailSafe, KilledControllerEndsTheCampaignAtOnceNamingThePlantsWatchdog) {
  const auto [ended, out] = campaign_after_controller_signal(SIGKILL);
  RecordProperty("campaign_end_after_controller_kill_ms", static_cast<int>(ended * 1000));
  EXPECT_LT(ended, 1.0);
  const std::string error = out.value("error", "");
  // The plant's watchdog (25 lockstep timeouts of 20 ms) disabled the inverter.
  EXPECT_EQ(error.rfind("watchdog: controller silent at step ", 0), 0u) << error;
  EXPECT_EQ(out["de_energised"].value("inverter_off", false), true) << out["de_energised"];
  EXPECT_NE(bus.status.fault_flags & bus::kFaultWatchdog, 0);
}

TEST_F(FailSafe, StoppedControllerEndsTheCampaignAtOnceAsSilent) {
  const auto [ended, out] = campaign_after_controller_signal(SIGSTOP);
  ctrl.send(SIGCONT);
  RecordProperty("campaign_end_after_controller_stop_ms", static_cast<int>(ended * 1000));
  EXPECT_LT(ended, 1.0);
  // Seen from the bus a stopped controller is a killed one: the plant's watchdog
  // names it silent (before the campaign's own 1 s guard for plants without one).
  const std::string error = out.value("error", "");
  EXPECT_NE(error.find("controller silent"), std::string::npos) << error;
}

TEST_F(FailSafe, RelayAboveTheInvertersLinearRangeIsRefusedBeforeAnythingMoves) {
  // The plant is heard first, so that "nothing moved" is an observation.
  ASSERT_TRUE(bus.wait_for([&] { return bus.statuses > 0; }, 10s));
  testing::child_process campaign(tune({"--loop", "current_d", "--relay-amplitude", "200"}));
  EXPECT_EQ(campaign.wait(10s), 2);
  const json out = outcome(campaign);
  EXPECT_EQ(out.value("status", ""), "refused");
  const std::string error = out.value("error", "");
  EXPECT_EQ(error.rfind("relay_amplitude: expected relay_amplitude + |relay_bias| <= 155.9 V", 0), 0u) << error;
  EXPECT_NE(error.find("got 200"), std::string::npos) << error;
  bus.wait_for([] { return false; }, 200ms);  // two more status periods
  EXPECT_FALSE(bus.scenario_seen) << "the plant was reset";
  EXPECT_FALSE(bus.inverter_was_on) << "the inverter switched";
  EXPECT_EQ(bus.record_blocks, 0);
}

TEST_F(FailSafe, ScalarLoopOnADriveIsRefusedBeforeAnythingMoves) {
  ASSERT_TRUE(bus.wait_for([&] { return bus.statuses > 0; }, 10s));
  testing::child_process campaign(tune({"--loop", "scalar"}));
  EXPECT_EQ(campaign.wait(10s), 2);
  const std::string error = outcome(campaign).value("error", "");
  EXPECT_EQ(error.rfind("loop: \"scalar\" needs a single-channel plant", 0), 0u) << error;
  EXPECT_FALSE(bus.scenario_seen);
  EXPECT_FALSE(bus.inverter_was_on);
}

// POST /api/campaigns checks the request against the plant the dashboard has
// heard of (its ground truth, published once a second): HTTP 400, nothing moves.
TEST_F(FailSafe, DashboardRefusesARelayBeyondTheLinearRangeWithHttp400) {
  const auto store = (std::filesystem::temp_directory_path() / (rig + "-serve.sqlite")).string();
  // The test runs in its own network namespace: a port of its own.
  const auto port = static_cast<unsigned short>(30000 + ::getpid() % 20000);
  testing::child_process serve({RELAYRIG_RIG, "serve", "--port", std::to_string(port), "--store", store, "--lcm-url", url});
  std::string last;
  auto plant_known = [&] {
    try {
      const auto r = web::test::http_exchange(port, "GET", "/api/rigs");
      last = r.body;
      const json rigs = json::parse(r.body);
      for (const auto& peer : rigs["rigs"])
        if (peer["rig_id"] == rig && peer.contains("plant")) return true;
    } catch (const std::exception& e) {
      last = e.what();  // not listening yet
    }
    return false;
  };
  ASSERT_TRUE(bus.wait_for(plant_known, 15s)) << "the dashboard did not hear the plant within 15 s: " << last;
  const auto r = web::test::http_exchange(port, "POST", "/api/campaigns",
                                        json{{"rig_id", rig}, {"loop", "current_d"}, {"relay_amplitude", 200}}.dump(),
                                        "Content-Type: application/json\r\n");
  EXPECT_EQ(r.status, 400) << r.body;
  const std::string error = json::parse(r.body, nullptr, false).value("error", "");
  EXPECT_EQ(error.rfind("relay_amplitude: expected relay_amplitude + |relay_bias| <= 155.9 V", 0), 0u) << r.body;
  bus.wait_for([] { return false; }, 200ms);
  EXPECT_FALSE(bus.scenario_seen);
  EXPECT_FALSE(bus.inverter_was_on);
  serve.terminate();
  EXPECT_EQ(serve.wait(10s), 0);
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(store + suffix);
}

json runs_in(const std::string& store) {
  testing::child_process runs({RELAYRIG_RIG, "runs", "--store", store, "--json"});
  EXPECT_EQ(runs.wait(10s), 0);
  return json::parse(runs.output(), nullptr, false);
}

TEST_F(FailSafe, KilledRunShowsAsInterruptedOnTheNextOpenAndALiveOneDoesNot) {
  const auto store = (std::filesystem::temp_directory_path() / (rig + ".sqlite")).string();
  std::filesystem::remove(store);
  auto argv = endless_relay();
  argv.insert(argv.end(), {"--store", store});
  testing::child_process campaign(argv);
  await_relay_running();
  // Its owner is alive: opening the store (rig runs) leaves it running.
  const json live = runs_in(store);
  ASSERT_EQ(live["runs"].size(), 1u) << live;
  EXPECT_EQ(live["runs"][0]["status"], "running");
  campaign.send(SIGKILL);
  EXPECT_EQ(campaign.wait(5s), -SIGKILL);
  const json after = runs_in(store);
  ASSERT_EQ(after["runs"].size(), 1u) << after;
  EXPECT_EQ(after["runs"][0]["status"], "interrupted");
  EXPECT_TRUE(after["runs"][0]["last_seen_utc"].is_string()) << after;
  std::filesystem::remove(store);
  std::filesystem::remove(store + "-wal");
  std::filesystem::remove(store + "-shm");
}

}  // namespace
}  // namespace relayrig

namespace relayrig {
namespace {
TEST(RigCtrlFlags, LeaseOutsideItsRangeExitsTwo) {
  for (const char* bad : {"0", "61", "x"}) {
    testing::child_process ctrl({RELAYRIG_RIG, "ctrl", "--rig-id", "lease-flag", "--lease-s", bad, "--max-steps", "1"});
    EXPECT_EQ(ctrl.wait(std::chrono::seconds(10)), 2) << bad;
  }
}
}  // namespace
}  // namespace relayrig
