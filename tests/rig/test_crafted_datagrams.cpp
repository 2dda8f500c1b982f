// No datagram ends a process (docs/lcm-contract.md, "Bad input"): a whole rig
// — plantsim, rig ctrl, rig serve and a rig tune campaign, each its own
// process on the real UDP multicast bus — while this process publishes
// malformed messages of every contract type on every channel of the rig:
// string lengths zero, negative and beyond the datagram, telemetry_t's array
// lengths negative and huge, and messages cut short. Every process must still
// be running afterwards and the campaign must finish with its usual result.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "bus/contract.hpp"
#include "bus/lcm_bus.hpp"
#include "support/child_process.hpp"
#include "support/crafted_datagrams.hpp"

namespace relayrig {
namespace {

using namespace std::chrono_literals;
using json = nlohmann::json;

// Malformed datagrams of every contract type: the bad lengths of the types
// with strings or arrays, and truncations of all of them.
template <class... Msg>
struct malformed_datagrams {
  static std::vector<testing::crafted_datagram> of_every_type() {
    std::vector<testing::crafted_datagram> out;
    (add<Msg>(out), ...);
    return out;
  }
  template <class M>
  static void add(std::vector<testing::crafted_datagram>& out) {
    for (auto& d : testing::bad_length_datagrams<M>())
      out.push_back({std::string(M::getTypeName()) + " " + d.defect, d.bytes});
    const auto good = testing::bytes_of(testing::sample<M>());
    for (std::size_t cut : {good.size() - 1, good.size() / 2, std::size_t{9}})
      out.push_back({std::string(M::getTypeName()) + " cut to " + std::to_string(cut),
                     std::vector<std::uint8_t>(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(cut))});
  }
};

constexpr std::string_view kChannelNames[] = {
    bus::channel_name::kSensors,         bus::channel_name::kScalarSensors, bus::channel_name::kActuation,
    bus::channel_name::kScalarActuation, bus::channel_name::kCtrlCommand,   bus::channel_name::kCtrlAck,
    bus::channel_name::kTestRecord,      bus::channel_name::kScenario,      bus::channel_name::kPlantStatus,
    bus::channel_name::kGroundTruth,     bus::channel_name::kTelemetry,     bus::channel_name::kEvents,
    bus::channel_name::kHeartbeat};

TEST(CraftedDatagrams, EveryProcessOfARigSurvivesThemAndTheCampaignFinishes) {
  const std::string rig = testing::unique_rig_id("crafted");
  // A multicast group and port of its own: every socket on a group hears every
  // datagram of it, and this flood must not reach the processes of the tests
  // that run beside it.
  const std::string url = "udpm://239.255.76.68:7671?ttl=0&recv_buf_size=2097152";
  const std::string store = ::testing::TempDir() + "crafted-" + rig + ".sqlite";
  std::remove(store.c_str());

  // The test's own bus: it sends the crafted datagrams and follows the
  // campaign's events and the plant's status (its own subscriptions hear the
  // crafted datagrams too, and must reject them like every other process).
  bus::lcm_bus lcm(url);
  int started = 0, finished = 0;
  std::int64_t plant_rejected = 0;
  lcm.subscribe<tuning_event_t>(bus::channel(rig, bus::channel_name::kEvents),
                                [&](const tuning_event_t& e, const bus::message_info&) {
                                  started += e.kind == "campaign_started";
                                  finished += e.kind == "campaign_finished";
                                });
  lcm.subscribe<plant_status_t>(
      bus::channel(rig, bus::channel_name::kPlantStatus),
      [&](const plant_status_t& s, const bus::message_info&) { plant_rejected = s.rejected_messages; });

  testing::child_process plant{{RELAYRIG_PLANTSIM, "run", "--preset", "seed1-first-order", "--rig-id", rig, "--mode",
                                "lockstep", "--lcm-url", url}};
  testing::child_process ctrl{{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url}};
  testing::child_process serve{{RELAYRIG_RIG, "serve", "--port", "0", "--store", store, "--lcm-url", url}};
  testing::child_process tune{{RELAYRIG_RIG, "tune", "--rig-id", rig, "--lcm-url", url, "--delays", "1,5",
                               "--phase-margins", "60", "--no-validate"}};

  const auto datagrams = testing::all_contract_types<malformed_datagrams>::of_every_type();
  std::vector<std::string> channels;
  for (auto name : kChannelNames) channels.push_back(bus::channel(rig, name));

  // One round: every crafted datagram on every channel of the rig. Rounds go
  // on until the campaign ends (bounded by the campaign's own timeouts and by
  // the cap below). A channel's burst sent between campaign_started and
  // campaign_finished has certainly reached a subscribed rig tune mid-campaign
  // (counted by burst: a campaign can be shorter than one 0.4 s round).
  const auto cap = std::chrono::steady_clock::now() + 60s;
  int rounds = 0, bursts_during_campaign = 0;
  std::int64_t sent = 0, attempted = 0;
  while (tune.running() && std::chrono::steady_clock::now() < cap) {
    for (const auto& c : channels) {
      if (!tune.running()) break;
      const bool during_campaign = started > 0 && finished == 0;
      for (const auto& d : datagrams)
        sent += lcm.publish_raw(c.c_str(), d.bytes.data(), static_cast<int>(d.bytes.size()));
      attempted += static_cast<std::int64_t>(datagrams.size());
      // One channel's burst every 30 ms, a round in about 0.4 s (some 7,000
      // datagrams/s for every process to reject); listening in between.
      const auto next = std::chrono::steady_clock::now() + 30ms;
      while (std::chrono::steady_clock::now() < next) lcm.wait(5ms);
      if (during_campaign && finished == 0) ++bursts_during_campaign;
    }
    ++rounds;
  }
  const int tune_exit = tune.wait(5s);
  for (int i = 0; i < 20 && finished == 0; ++i) lcm.wait(10ms);

  EXPECT_EQ(sent, attempted) << "datagrams LCM refused to send";
  EXPECT_GT(bursts_during_campaign, 0) << rounds << " rounds, no burst while the campaign ran";
  std::printf("%d rounds of %zu datagrams on %zu channels, %d channel bursts while the campaign ran\n", rounds,
              datagrams.size(), channels.size(), bursts_during_campaign);
  // The other three processes are still up.
  EXPECT_TRUE(plant.running()) << "plantsim exited";
  EXPECT_TRUE(ctrl.running()) << "rig ctrl exited";
  EXPECT_TRUE(serve.running()) << "rig serve exited";
  // This process rejected its share too, and no handler threw.
  EXPECT_GT(lcm.total_rejections().malformed, 0);
  EXPECT_EQ(lcm.handler_errors(), 0);
  // plantsim counted what reached its subscriptions (SCENARIO, ACTUATION1).
  EXPECT_GT(plant_rejected, 0);

  // The campaign finished with its usual result: seed 1 Table 1's periods for
  // delays 1 and 5 (16 and 32 samples at 80 us) and a design for each.
  ASSERT_EQ(tune_exit, 0) << tune.output();
  const json out = json::parse(tune.output());
  for (const char* key : {"campaign_id", "run_id", "status", "error", "points", "truth_nyquist"})
    EXPECT_TRUE(out.contains(key)) << key;
  EXPECT_EQ(out["status"], "finished") << out["error"];
  ASSERT_EQ(out["points"].size(), 2u);
  const int periods[] = {16, 32};
  for (std::size_t i = 0; i < 2; ++i) {
    const auto& p = out["points"][i];
    EXPECT_EQ(p["status"], "identified") << p.dump();
    EXPECT_DOUBLE_EQ(p["period_samples"].get<double>(), periods[i]);
    EXPECT_TRUE(p.contains("kp")) << p.dump();
  }

  // And they stop cleanly when asked.
  for (auto* p : {&serve, &ctrl, &plant}) {
    p->terminate();
    EXPECT_EQ(p->wait(10s), 0);
  }
  std::remove(store.c_str());
}

}  // namespace
}  // namespace relayrig
