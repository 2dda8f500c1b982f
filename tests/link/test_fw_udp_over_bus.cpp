// fw-udp — the emulated firmware through the C link on a plain UDP socket — against plantsim and
// `rig tune` as separate processes on the real udpm bus: plantsim cannot tell it from `rig ctrl`,
// a campaign identifies and designs exactly what it does against `rig ctrl`, and bad datagrams on the
// bus are counted by fw-udp without disturbing the lockstep.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <thread>

#include "bus/contract.hpp"
#include "bus_peer.hpp"
#include "lockstep_checks.hpp"
#include "link_test_support.hpp"
#include "support/child_process.hpp"
#include "support/lcm_samples.hpp"

namespace relayrig {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using testing::expect_clean_lockstep;
using testing::parse;

TEST(FwUdpOverBus, PlantsimRunsTwentyThousandLockstepStepsAgainstItWithNothingLost) {
  const std::string rig = testing::unique_rig_id("fwudp");
  const std::string url = testing::isolated_lcm_url();
  testing::child_process board({RELAYRIG_FW_UDP, "--rig-id", rig, "--lcm-url", url, "--idle-exit", "1"});
  testing::child_process plant({RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig, "--mode",
                                "lockstep", "--lcm-url", url, "--steps", "20000"});
  ASSERT_EQ(plant.wait(60s), 0) << plant.output();
  ASSERT_EQ(board.wait(10s), 0);
  const json p = parse(plant), b = parse(board);
  EXPECT_EQ(p.value("converter_delay_steps", -1), 1);  // two steps in flight
  expect_clean_lockstep(p, b, 20000);
  EXPECT_EQ(b["link"].value("errors", -1), 0) << b.dump();
  EXPECT_EQ(b.value("transport", ""), "udp");
}

// A realtime plant's sensors and actuation travel on the bus's port + 1; fw-udp
// --realtime opens that socket beside the bus's. Without it the plant takes no
// answer in and its realtime watchdog trips. Timing is the benchmark's business
// (scripts/bench-realtime.sh): here only that the link answers in realtime mode.
// fw-udp is not a real-time thread (a 5 ms poll), and on a loaded host it
// answers a fraction of the periods (skipping to the newest sensors): a tenth
// is required, where without the port there is none.
TEST(FwUdpOverBus, ARealtimePlantTakesItsAnswersOnTheRealtimePort) {
  const std::string rig = testing::unique_rig_id("fwrt");
  const std::string url = testing::isolated_lcm_url();
  testing::child_process board({RELAYRIG_FW_UDP, "--rig-id", rig, "--lcm-url", url, "--realtime", "--idle-exit", "1"});
  std::this_thread::sleep_for(300ms);
  // SCHED_OTHER and no pinning: a test must not take its neighbours' CPUs (docs/realtime.md, "Defaults").
  testing::child_process plant({RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig, "--mode",
                                "realtime", "--lcm-url", url, "--steps", "12500", "--rt-priority", "0", "--rt-cpu",
                                "-1"});
  ASSERT_EQ(plant.wait(60s), 0) << plant.output();
  ASSERT_EQ(board.wait(10s), 0);
  const json p = parse(plant), b = parse(board);
  EXPECT_GT(p.value("answers_accepted", 0), 12500 / 10) << p.dump();
  EXPECT_GT(b.value("steps", 0), 12500 / 10) << b.dump();
}

TEST(FwUdpOverBus, BadDatagramsAreCountedByTheBoardAndTheLockstepGoesOn) {
  const std::string rig = testing::unique_rig_id("fwbad");
  const std::string url = testing::isolated_lcm_url();
  testing::bus_peer peer(url);
  testing::child_process board({RELAYRIG_FW_UDP, "--rig-id", rig, "--lcm-url", url, "--idle-exit", "1"});
  ASSERT_TRUE(peer.wait_for(bus::channel(rig, bus::channel_name::kHeartbeat), 5s)) << "fw-udp never joined the bus";

  const std::string sensors_channel = bus::channel(rig, bus::channel_name::kSensors);
  const auto good = testing::cpp_encoded(testing::sample<phase_sensors_t>());
  auto wrong_magic = testing::datagram(sensors_channel, good);
  wrong_magic[0] = 'X';
  std::vector<std::uint8_t> long_channel = {0x4c, 0x43, 0x30, 0x32, 0, 0, 0, 9};
  long_channel.insert(long_channel.end(), 100, 'R');  // no NUL within LCM's 63 characters
  long_channel.push_back(0);
  // "LC03": the first of two fragments of a 100-byte message, well formed (so that liblcm in other
  // processes on the bus keeps it within bounds), refused by the board.
  std::vector<std::uint8_t> fragment = {0x4c, 0x43, 0x30, 0x33, 0, 0, 0, 9, 0, 0, 0, 100, 0, 0, 0, 0, 0, 0, 0, 2};
  fragment.insert(fragment.end(), sensors_channel.begin(), sensors_channel.end());
  fragment.push_back(0);
  fragment.insert(fragment.end(), good.begin(), good.begin() + 40);
  const auto foreign = testing::datagram(sensors_channel, testing::cpp_encoded(testing::sample<scalar_sensors_t>()));
  const auto truncated = testing::datagram(sensors_channel, std::vector<std::uint8_t>(good.begin(), good.end() - 3));
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(peer.send(wrong_magic));
    ASSERT_TRUE(peer.send(long_channel));
    ASSERT_TRUE(peer.send(fragment));
    ASSERT_TRUE(peer.send(foreign));
    ASSERT_TRUE(peer.send(truncated));
    ASSERT_TRUE(peer.send({0x4c, 0x43}));  // shorter than a header
  }
  testing::child_process plant({RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig, "--mode",
                                "lockstep", "--lcm-url", url, "--steps", "5000"});
  ASSERT_EQ(plant.wait(60s), 0) << plant.output();
  ASSERT_EQ(board.wait(10s), 0);
  const json p = parse(plant), b = parse(board);
  expect_clean_lockstep(p, b, 5000);
  const json& c = b["link"];
  EXPECT_EQ(c.value("bad_magic", -1), 3) << c.dump();
  EXPECT_EQ(c.value("channel_too_long", -1), 3);
  EXPECT_EQ(c.value("fragments_refused", -1), 3);
  EXPECT_EQ(c.value("foreign_fingerprint", -1), 3);
  EXPECT_EQ(c.value("malformed", -1), 3);
  EXPECT_EQ(c.value("truncated_header", -1), 3);
  EXPECT_EQ(c.value("errors", -1), 18);
}

// `rig tune`'s points, without the count of repeated experiments (a lost record block on a loaded
// machine repeats one; the repeat measures the same samples).
json tune_points(const std::string& rig, const std::string& url) {
  testing::child_process tune({RELAYRIG_RIG, "tune", "--rig-id", rig, "--lcm-url", url, "--delays", "1,5",
                               "--phase-margins", "60"});
  EXPECT_EQ(tune.wait(60s), 0) << tune.output();
  json j = parse(tune);
  EXPECT_EQ(j.value("status", ""), "finished") << j.dump().substr(0, 2000);
  json points = j.value("points", json::array());
  for (auto& p : points) p.erase("experiment_retries");
  return points;
}

TEST(FwUdpOverBus, ACampaignFindsTheSamePointsAndGainsAsAgainstRigCtrl) {
  // Two rigs on one bus at once: seed 1's first-order plant with `rig ctrl`, and with fw-udp.
  const std::string url = testing::isolated_lcm_url();
  const std::string rig_a = testing::unique_rig_id("tune-ctrl"), rig_b = testing::unique_rig_id("tune-fw");
  testing::child_process plant_a({RELAYRIG_PLANTSIM, "run", "--preset", "seed1-first-order", "--rig-id", rig_a,
                                  "--mode", "lockstep", "--lcm-url", url});
  testing::child_process plant_b({RELAYRIG_PLANTSIM, "run", "--preset", "seed1-first-order", "--rig-id", rig_b,
                                  "--mode", "lockstep", "--lcm-url", url});
  testing::child_process ctrl({RELAYRIG_RIG, "ctrl", "--rig-id", rig_a, "--lcm-url", url});
  testing::child_process board({RELAYRIG_FW_UDP, "--rig-id", rig_b, "--lcm-url", url});
  json with_ctrl, with_board;
  std::thread a([&] { with_ctrl = tune_points(rig_a, url); });
  with_board = tune_points(rig_b, url);
  a.join();
  ASSERT_EQ(with_board.size(), 2u);
  for (const auto& p : with_board) {
    ASSERT_EQ(p.value("status", ""), "identified") << p.dump().substr(0, 500);
    ASSERT_EQ(p.at("designs").size(), 1u);
  }
  // The same firmware code on the same samples: the link must deliver every sample unchanged and in
  // order, so every figure is bit-identical (periods, Fourier and describing-function points, gains,
  // validation step metrics).
  EXPECT_EQ(with_board, with_ctrl);
  board.terminate();
  ASSERT_EQ(board.wait(10s), 0);
  const json b = parse(board);
  EXPECT_GT(b.value("commands", 0), 0);
  EXPECT_EQ(b.value("acks", -1), b.value("commands", -2));
  EXPECT_GT(b.value("record_blocks", 0), 0);
  EXPECT_EQ(b["link"].value("errors", -1), 0);
}

}  // namespace
}  // namespace relayrig
