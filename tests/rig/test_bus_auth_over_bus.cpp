// Bus authentication between the rig's processes over the real UDP multicast
// bus (docs/security.md, "The bus"): plantsim, rig ctrl and rig tune with the
// same --bus-key; this test process plays the forger, who can send anything to
// the group but holds no key. A forged command must not start a relay test, a
// forged record must not become the campaign's result, and both are counted.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/stat.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "bus/auth.hpp"
#include "bus/contract.hpp"
#include "bus/lcm_bus.hpp"
#include "realtime/clock.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/heartbeat_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "support/bus_wait.hpp"
#include "support/child_process.hpp"

namespace relayrig {
namespace {

using namespace std::chrono_literals;
namespace ch = bus::channel_name;

std::string write_key(const std::filesystem::path& path, char digit, mode_t mode) {
  std::ofstream(path) << std::string(64, digit) << "\n";
  chmod(path.c_str(), mode);
  return path.string();
}

class BusAuthOverBus : public ::testing::Test {
 protected:
  const std::string rig = testing::unique_rig_id("busauth");
  const std::string url = testing::test_lcm_url();
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("busauth-" + std::to_string(getpid()));
  const std::string key = (std::filesystem::create_directories(dir), write_key(dir / "rig.key", 'a', 0600));
  testing::child_process plant{{RELAYRIG_PLANTSIM, "run", "--preset", "seed1-first-order", "--rig-id", rig, "--mode",
                                "lockstep", "--lcm-url", url, "--bus-key", key}};
  testing::child_process ctrl{{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url, "--bus-key", key}};
  void TearDown() override { std::filesystem::remove_all(dir); }

  // A relay test of 50 on the scalar loop, with its own lease and record: what a forger would start.
  static ctrl_command_t relay_test(std::int64_t request_id) {
    ctrl_command_t c{};
    c.utime = realtime::wall_utime();
    c.request_id = request_id;
    c.mode = ctrl_command_t::MODE_RELAY;
    c.loop = ctrl_command_t::LOOP_SCALAR;
    c.current_limit_a = 100.0;
    c.voltage_limit_v = 100.0;
    c.relay_amplitude = 50.0;
    c.relay_delay_samples = 1;
    c.record_samples = 3000;
    c.lease_s = 5.0;
    return c;
  }
};

TEST_F(BusAuthOverBus, AForgedOrReplayedCommandOrScenarioStartsNothingAndIsCounted) {
  bus::lcm_bus forger(url, nullptr);  // no key: what anyone on the group can send
  std::string ctrl_state;
  std::set<std::int64_t> acked;
  std::int64_t statuses = 0, statuses_energised = 0, forged_records = 0, forged_scenario_answers = 0;
  forger.subscribe<heartbeat_t>(bus::channel(rig, ch::kHeartbeat), [&](const heartbeat_t& h, const bus::message_info&) {
    if (h.role == "ctrl") ctrl_state = h.state;
  });
  forger.subscribe<ctrl_ack_t>(bus::channel(rig, ch::kCtrlAck),
                               [&](const ctrl_ack_t& a, const bus::message_info&) { acked.insert(a.request_id); });
  forger.subscribe<plant_status_t>(bus::channel(rig, ch::kPlantStatus), [&](const plant_status_t& s, const bus::message_info&) {
    ++statuses;
    if (s.inverter_enabled) ++statuses_energised;
    if (s.last_request_id == 6161) ++forged_scenario_answers;
  });
  forger.subscribe<test_record_t>(bus::channel(rig, ch::kTestRecord), [&](const test_record_t& r, const bus::message_info&) {
    if (r.request_id == 4242 || r.request_id == 4343) ++forged_records;
  });
  const std::string commands = bus::channel(rig, ch::kCtrlCommand);
  // The controller is up (heartbeat) and the plant steps (it answers the controller's first sensors).
  ASSERT_TRUE(testing::listen_until(forger, [&] { return !ctrl_state.empty() && statuses > 0; }, 10s));

  // Unauthenticated, re-sent at 10 Hz for 1.5 s as an orchestrator renews its lease.
  const auto until = std::chrono::steady_clock::now() + 1500ms;
  while (std::chrono::steady_clock::now() < until) {
    forger.publish(commands, relay_test(4242));
    testing::listen_until(forger, [] { return false; }, 100ms);
  }
  // A forged scenario (the rotor unlocked, a load torque): the plant applies nothing and answers nothing.
  scenario_t forged_scenario{};
  forged_scenario.utime = realtime::wall_utime();
  forged_scenario.request_id = 6161;
  forged_scenario.reset = 1;
  forged_scenario.load_torque_nm = 5.0;
  forged_scenario.load_resistance_ohm = 1.0;
  forged_scenario.lockstep_timeout_us = 20000;
  forged_scenario.watchdog_timeouts = 25;
  forger.publish(bus::channel(rig, ch::kScenario), forged_scenario);
  // Under another key.
  bus::lcm_bus wrong_key(url, std::make_shared<const bus::bus_key>(std::vector<std::uint8_t>(32, 0xbb)));
  wrong_key.publish(commands, relay_test(4343));
  // A genuine command, captured and sent again: the first is taken, the copy is a replay.
  const auto rig_key = bus::bus_key::load(key);
  bus::auth_signer genuine(rig_key);
  ctrl_command_t off{};
  off.utime = realtime::wall_utime();
  off.request_id = 5151;
  off.current_limit_a = 100.0;
  off.voltage_limit_v = 100.0;
  std::vector<std::uint8_t> captured(static_cast<std::size_t>(off.getEncodedSize()));
  off.encode(captured.data(), 0, static_cast<int>(captured.size()));
  ASSERT_TRUE(genuine.sign(commands.c_str(), captured.data(), captured.size(), realtime::wall_utime()));
  forger.publish_raw(commands.c_str(), captured.data(), static_cast<int>(captured.size()));
  ASSERT_TRUE(testing::listen_until(forger, [&] { return acked.count(5151) > 0; }, 5s)) << "state: " << ctrl_state;
  acked.erase(5151);
  forger.publish_raw(commands.c_str(), captured.data(), static_cast<int>(captured.size()));
  // The heartbeat (1 Hz) reports every kind refused.
  const bool reported = testing::listen_until(
      forger,
      [&] {
        return ctrl_state.find("unauthenticated") != std::string::npos &&
               ctrl_state.find("wrong bus key") != std::string::npos && ctrl_state.find("replayed") != std::string::npos;
      },
      5s);
  EXPECT_TRUE(reported) << ctrl_state;

  // Nothing moved: no acknowledgement of the forged commands nor of the replay, no
  // record, the plant's inverter never on, the controller disabled.
  EXPECT_EQ(acked.count(4242), 0u);
  EXPECT_EQ(acked.count(4343), 0u);
  EXPECT_EQ(acked.count(5151), 0u) << "a replay of an acknowledged command was answered again";
  EXPECT_EQ(forged_records, 0);
  EXPECT_GT(statuses, 10);
  EXPECT_EQ(statuses_energised, 0);
  EXPECT_NE(ctrl_state.find("disabled"), std::string::npos) << ctrl_state;

  // And its summary counts them by kind: 15 unauthenticated copies were sent (a
  // datagram lost on a loaded host is not counted, so at least one).
  ctrl.terminate();
  ASSERT_EQ(ctrl.wait(10s), 0);
  const auto summary = nlohmann::json::parse(ctrl.output());
  EXPECT_EQ(summary["bus_auth"]["key"], true) << summary.dump();
  const auto& refused = summary["bus_auth"]["refused"];
  EXPECT_GE(refused["unauthenticated"].get<int>(), 1) << summary.dump();
  EXPECT_LE(refused["unauthenticated"].get<int>(), 15) << summary.dump();
  EXPECT_EQ(refused["wrong_key"], 1) << summary.dump();
  EXPECT_EQ(refused["replayed"], 1) << summary.dump();
  EXPECT_EQ(summary["refused"], 0) << summary.dump();  // the command gate never saw them

  EXPECT_EQ(forged_scenario_answers, 0);
  plant.terminate();
  ASSERT_EQ(plant.wait(10s), 0);
  const auto plant_summary = nlohmann::json::parse(plant.output());
  EXPECT_EQ(plant_summary["bus_auth"]["refused"]["unauthenticated"], 1) << plant_summary.dump();
}

// A forger who hears the campaign's relay command (commands are not secret)
// answers it at once with a whole record of its own: a clean relay cycle of 100
// samples instead of the plant's 16 at one sample of delay.
struct record_forger {
  record_forger(bus::lcm_bus& bus, const std::string& rig) : bus_(bus), records_(bus::channel(rig, ch::kTestRecord)) {
    bus.subscribe<ctrl_command_t>(bus::channel(rig, ch::kCtrlCommand),
                                  [this](const ctrl_command_t& c, const bus::message_info&) { answer(c); });
  }
  void answer(const ctrl_command_t& c) {
    if (c.mode != ctrl_command_t::MODE_RELAY || c.record_samples <= 0 || !answered_.insert(c.request_id).second) return;
    for (int first = 0; first < c.record_samples; first += 64) {
      test_record_t r{};
      r.utime = realtime::wall_utime();
      r.request_id = c.request_id;
      r.first_step = first;
      r.count = std::min(64, c.record_samples - first);
      r.last_block = first + 64 >= c.record_samples ? 1 : 0;
      r.sample_time_s = 80e-6;
      for (int i = 0; i < r.count; ++i) {
        const int n = first + i;
        const double u = (n % 100) < 50 ? c.relay_amplitude : -c.relay_amplitude;
        r.relay_output[i] = r.loop_input[i] = u;
        r.loop_output[i] = std::sin(2 * 3.141592653589793 * (n % 100) / 100.0);
        r.relay_input[i] = -r.loop_output[i];
      }
      bus_.publish(records_, r);
      ++blocks;
    }
  }
  int blocks = 0;

 private:
  bus::lcm_bus& bus_;
  std::string records_;
  std::set<std::int64_t> answered_;
};

// rig tune (one relay test at one sample of delay, no validation) while the forger listens; its JSON output.
nlohmann::json tune_beside_a_forger(const std::string& rig, const std::string& url, const std::string& key,
                                    int& forged_blocks, const std::string& record_log = "") {
  bus::lcm_bus bus(url, nullptr);  // the forger holds no key
  record_forger forger(bus, rig);
  std::vector<std::string> argv{RELAYRIG_RIG, "tune", "--rig-id", rig, "--lcm-url", url, "--loop", "scalar",
                                "--delays", "1", "--phase-margins", "60", "--no-validate"};
  if (!key.empty()) argv.insert(argv.end(), {"--bus-key", key});
  if (!record_log.empty()) argv.insert(argv.end(), {"--record-log", record_log});
  testing::child_process tune{argv};
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  while (tune.running() && std::chrono::steady_clock::now() < deadline) bus.wait(5ms);
  const int code = tune.wait(1s);
  forged_blocks = forger.blocks;
  EXPECT_EQ(code, 0) << tune.output();
  return nlohmann::json::parse(tune.output(), nullptr, false);
}

// With the key the campaign refuses every forged block and identifies the plant from the genuine record.
TEST_F(BusAuthOverBus, AForgedRecordIsRefusedAndTheCampaignFinishesOnTheGenuineOne) {
  int forged_blocks = 0;
  const std::string log = (dir / "forged.lcmlog").string();
  const auto out = tune_beside_a_forger(rig, url, key, forged_blocks, log);
  ASSERT_GT(forged_blocks, 0) << "the forger never heard the campaign's relay command";
  ASSERT_EQ(out["status"], "finished") << out.dump();
  ASSERT_EQ(out["points"].size(), 1u);
  // Seed 1 Table 1: 781.25 Hz at one sample of delay, a period of 16 samples at 80 us (the forged one: 100).
  EXPECT_EQ(out["points"][0]["period_samples"].get<double>(), 16.0) << out["points"][0].dump();
  const auto& refused = out["bus_auth"]["refused"];
  EXPECT_GE(refused["unauthenticated"].get<int>(), 1) << out.dump();
  EXPECT_LE(refused["unauthenticated"].get<int>(), forged_blocks) << out.dump();
  // The recording holds the forger's blocks too (it keeps what it heard); `rig analyze` with the
  // key takes the records as the campaign did, and finds the same point.
  testing::child_process analyze{{RELAYRIG_RIG, "analyze", log, "--json", "--bus-key", key}};
  ASSERT_EQ(analyze.wait(60s), 0) << analyze.output();
  const auto a = nlohmann::json::parse(analyze.output(), nullptr, false);
  ASSERT_FALSE(a.is_discarded()) << analyze.output();
  ASSERT_EQ(a["campaigns"].size(), 1u) << a.dump();
  ASSERT_EQ(a["campaigns"][0]["points"].size(), 1u) << a.dump();
  EXPECT_EQ(a["campaigns"][0]["points"][0]["period_samples"].get<double>(), 16.0) << a["campaigns"][0]["points"][0].dump();
  EXPECT_GE(a["bus_auth"]["records_refused"]["unauthenticated"].get<int>(), 1) << a.dump();
}

// The problem the key solves, measured: without it the same forger's record is the campaign's result.
TEST(NoBusKeyOverBus, TheForgedRecordBecomesTheCampaignsResult) {
  const std::string rig = testing::unique_rig_id("nobuskey");
  const std::string url = testing::test_lcm_url();
  testing::child_process plant{{RELAYRIG_PLANTSIM, "run", "--preset", "seed1-first-order", "--rig-id", rig, "--mode",
                                "lockstep", "--lcm-url", url}};
  testing::child_process ctrl{{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url}};
  int forged_blocks = 0;
  const auto out = tune_beside_a_forger(rig, url, "", forged_blocks);
  ASSERT_GT(forged_blocks, 0);
  ASSERT_EQ(out["points"].size(), 1u) << out.dump();
  RecordProperty("forged_point", out["points"][0].dump());
  EXPECT_EQ(out["points"][0].value("period_samples", 0.0), 100.0) << out["points"][0].dump();
  EXPECT_FALSE(out.contains("bus_auth")) << out.dump();
}

TEST_F(BusAuthOverBus, ACampaignWithTheKeyOnEveryProcessCompletesAndRefusesNothing) {
  testing::child_process tune{{RELAYRIG_RIG, "tune", "--rig-id", rig, "--lcm-url", url, "--loop", "scalar", "--delays",
                               "3", "--phase-margins", "60", "--bus-key", key}};
  ASSERT_EQ(tune.wait(120s), 0) << tune.output();
  const auto out = nlohmann::json::parse(tune.output());
  ASSERT_EQ(out["status"], "finished") << out.dump();
  EXPECT_EQ(out["points"][0]["period_samples"].get<double>(), 24.0);  // seed 1 Table 1, 3 samples of delay
  EXPECT_EQ(out["bus_auth"]["refused"]["unauthenticated"], 0) << out.dump();
  EXPECT_EQ(out["bus_auth"]["refused"]["bad_mac"], 0) << out.dump();
  EXPECT_EQ(out["bus_auth"]["refused"]["replayed"], 0) << out.dump();
  // Its scenarios were authentic to the plant too: plantsim refused none.
  plant.terminate();
  ASSERT_EQ(plant.wait(10s), 0);
  const auto summary = nlohmann::json::parse(plant.output());
  EXPECT_EQ(summary["bus_auth"]["key"], true) << summary.dump();
  EXPECT_EQ(summary["bus_auth"]["refused"]["unauthenticated"], 0) << summary.dump();
}

// A campaign without the rig's key: the controller refuses its commands, so it
// hears no acknowledgement. The failure says why (the controller's heartbeat
// counts what it refused), not only that it timed out.
TEST_F(BusAuthOverBus, ACampaignWithoutTheKeyFailsNamingTheRefusals) {
  testing::child_process tune{{RELAYRIG_RIG, "tune", "--rig-id", rig, "--lcm-url", url, "--loop", "scalar", "--delays",
                               "3", "--phase-margins", "60"}};
  EXPECT_NE(tune.wait(120s), 0) << tune.output();
  const auto out = nlohmann::json::parse(tune.output(), nullptr, false);
  ASSERT_FALSE(out.is_discarded()) << tune.output();
  const std::string error = out.value("error", "");
  EXPECT_NE(error.find("no ctrl_ack_t"), std::string::npos) << error;
  EXPECT_NE(error.find("bus key refused"), std::string::npos) << error;
  EXPECT_NE(error.find("unauthenticated"), std::string::npos) << error;
}

// --spawn-local passes the file on: the rig it starts signs its records with the
// campaign's key (a controller without it would send records the campaign refuses).
TEST(BusKeySpawnLocal, TheLocalRigGetsTheKeyAndTheCampaignFinishes) {
  const auto dir = std::filesystem::temp_directory_path() / ("busauth-spawn-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string key = write_key(dir / "rig.key", 'c', 0600);
  testing::child_process tune{{RELAYRIG_RIG, "tune", "--spawn-local", "--preset", "seed1-first-order", "--lcm-url",
                               testing::test_lcm_url(), "--loop", "scalar", "--delays", "1", "--phase-margins", "60",
                               "--no-validate", "--bus-key", key}};
  ASSERT_EQ(tune.wait(120s), 0) << tune.output();
  const auto out = nlohmann::json::parse(tune.output());
  EXPECT_EQ(out["status"], "finished") << out.dump();
  EXPECT_EQ(out["points"][0]["period_samples"].get<double>(), 16.0) << out.dump();
  EXPECT_EQ(out["bus_auth"]["refused"]["unauthenticated"], 0) << out.dump();
  std::filesystem::remove_all(dir);
}

// A key file that cannot serve stops every process before it opens the bus: exit 2, the flag named.
TEST(BusKeyFlag, EveryProcessRefusesAMissingOrReadableOrShortKeyFile) {
  const auto dir = std::filesystem::temp_directory_path() / ("busauth-flags-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string url = testing::test_lcm_url();
  const std::string rig = testing::unique_rig_id("busauth-flags");
  const std::pair<std::string, std::string> files[] = {
      {(dir / "missing.key").string(), "cannot read it"},
      {write_key(dir / "shared.key", 'a', 0644), "(mode 0644): expected mode 0600"},
      {(std::ofstream(dir / "short.key") << std::string(40, 'a'), chmod((dir / "short.key").c_str(), 0600),
        (dir / "short.key").string()),
       "expected at least 64 hex digits"}};
  const std::vector<std::string> programs = {
      std::string(RELAYRIG_PLANTSIM) + " run --preset seed1-first-order --mode lockstep --rig-id " + rig,
      std::string(RELAYRIG_RIG) + " ctrl --rig-id " + rig, std::string(RELAYRIG_RIG) + " tune --rig-id " + rig,
      std::string(RELAYRIG_RIG) + " accept /nonexistent-suite.json --rig-id " + rig,
      std::string(RELAYRIG_RIG) + " serve --port 0"};
  for (const auto& program : programs) {
    for (const auto& [file, why] : files) {
      testing::child_process p{{"/bin/sh", "-c", program + " --lcm-url '" + url + "' --bus-key '" + file + "' 2>&1"}};
      EXPECT_EQ(p.wait(20s), 2) << program << " --bus-key " << file << ": " << p.output();
      EXPECT_NE(p.output().find("error: --bus-key: '" + file + "'"), std::string::npos) << p.output();
      EXPECT_NE(p.output().find(why), std::string::npos) << p.output();
    }
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace relayrig
