// A lost block of the test record, the last one included, is a gap: the
// campaign repeats the test and counts what was lost (docs/lcm-contract.md,
// "Commands and acknowledgements"). The rig here is a stand-in on the real
// udpm bus, in this process: it answers scenarios and commands like plantsim
// and rig ctrl, and streams a real relay record (the tuner's simulation of seed
// 1's plant) with chosen blocks left out, which no real rig can do on demand.
#include <gtest/gtest.h>

#include <atomic>
#include <set>
#include <thread>

#include "bus/contract.hpp"
#include "bus/lcm_bus.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/heartbeat_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "rig/campaign.hpp"
#include "support/child_process.hpp"
#include "tuner/relay_simulation.hpp"

namespace relayrig::rig {
namespace {

using namespace std::chrono_literals;

constexpr double kTs = 80e-6;

class stand_in_rig {
 public:
  // drop[n]: the block indices left out of the n-th relay test's record.
  stand_in_rig(const std::string& url, const std::string& rig, std::vector<std::set<int>> drop)
      : lcm_(url), rig_(rig), drop_(std::move(drop)) {
    namespace ch = bus::channel_name;
    lcm_.subscribe<scenario_t>(bus::channel(rig, ch::kScenario), [this](const scenario_t& s, const bus::message_info&) {
      status_.last_request_id = s.request_id;
      publish_status();
    });
    lcm_.subscribe<ctrl_command_t>(bus::channel(rig, ch::kCtrlCommand), [this](const ctrl_command_t& c, const bus::message_info&) {
      on_command(c);
    });
    status_.preset = "stand-in first order";
    status_.sample_time_s = kTs;
    thread_ = std::thread([this] { run(); });
  }
  ~stand_in_rig() {
    done_ = true;
    thread_.join();
  }
  int relay_tests() const { return relay_tests_; }

 private:
  void on_command(const ctrl_command_t& c) {
    ctrl_ack_t a{};
    a.request_id = c.request_id;
    a.accepted = 1;
    a.applied = c;
    a.current_sample_time_s = kTs;
    a.speed_sample_time_s = 50 * kTs;
    lcm_.publish(bus::channel(rig_, bus::channel_name::kCtrlAck), a);
    if (c.request_id == streaming_ || c.mode != ctrl_command_t::MODE_RELAY) return;  // a renewal, or no record
    streaming_ = c.request_id;
    tuner::relay_experiment_config cfg;
    cfg.sample_time_s = kTs;
    cfg.relay_amplitude = c.relay_amplitude;
    cfg.loop_delay_samples = c.relay_delay_samples;
    cfg.filter_tc_s = c.relay_filter_tc_s;
    const auto rec = tuner::record_relay_experiment({500.0, 250.0, 0.0}, cfg, static_cast<std::size_t>(c.record_samples));
    const std::set<int> drop = relay_tests_ < static_cast<int>(drop_.size()) ? drop_[relay_tests_] : std::set<int>{};
    ++relay_tests_;
    const int blocks = (c.record_samples + 63) / 64;
    for (int b = 0; b < blocks; ++b) {
      test_record_t r{};
      r.request_id = c.request_id;
      r.first_step = step_ + b * 64;
      r.count = std::min(64, c.record_samples - b * 64);
      r.last_block = b == blocks - 1;
      r.sample_time_s = kTs;
      for (int i = 0; i < r.count; ++i) {
        const auto n = static_cast<std::size_t>(b * 64 + i);
        r.relay_output[i] = r.loop_input[i] = rec.relay_output[n];
        r.relay_input[i] = rec.relay_input[n];
        r.loop_output[i] = rec.plant_output[n];
      }
      if (!drop.count(b)) lcm_.publish(bus::channel(rig_, bus::channel_name::kTestRecord), r);
    }
    step_ += blocks * 64;  // the plant steps on past the record
  }

  void publish_status() {
    status_.step = step_;
    lcm_.publish(bus::channel(rig_, bus::channel_name::kPlantStatus), status_);
  }

  void run() {
    ground_truth_t g{};
    g.preset = status_.preset;
    g.machine = "first-order";
    g.sample_time_s = kTs;
    g.k = 500.0;
    g.p = 250.0;
    heartbeat_t heartbeat{};  // as rig ctrl says what it steps
    heartbeat.rig_id = rig_;
    heartbeat.role = "ctrl";
    heartbeat.contract_version = bus::kContractVersion;
    heartbeat.state = "stepping scalar; relay";
    auto last = std::chrono::steady_clock::now() - 1s;
    while (!done_) {
      lcm_.wait(5ms);
      if (std::chrono::steady_clock::now() - last < 20ms) continue;
      last = std::chrono::steady_clock::now();
      step_ += 250;  // 20 ms of plant time at 80 us
      publish_status();
      lcm_.publish(bus::channel(rig_, bus::channel_name::kGroundTruth), g);
      lcm_.publish(bus::channel(rig_, bus::channel_name::kHeartbeat), heartbeat);
    }
  }

  bus::lcm_bus lcm_;
  std::string rig_;
  std::vector<std::set<int>> drop_;
  plant_status_t status_{};
  std::int64_t step_ = 1000;
  std::int64_t streaming_ = -1;
  std::atomic<int> relay_tests_{0};
  std::atomic<bool> done_{false};
  std::thread thread_;
};

campaign_request one_relay_test(const std::string& rig) {
  campaign_request req;
  req.rig_id = rig;
  req.delays_samples = {5};
  req.validate = false;
  req.record_samples = 1000;  // 16 blocks, the last of 40 samples
  req.experiment_timeout_s = 20.0;
  return req;
}

TEST(RecordGaps, LostLastBlockAndLostMiddleBlockAreRepeatedAndCounted) {
  const std::string rig = testing::unique_rig_id("gaps");
  stand_in_rig stand_in(testing::test_lcm_url(), rig, {{15}, {7}, {}});
  std::atomic<bool> stop{false};
  const auto out = run_campaign(one_relay_test(rig), testing::test_lcm_url(), nullptr, {}, stop);
  ASSERT_EQ(out.status, "finished") << out.error;
  EXPECT_EQ(stand_in.relay_tests(), 3);
  EXPECT_EQ(out.points.at(0).value("experiment_retries", -1), 2);
  EXPECT_EQ(out.points.at(0).value("status", ""), "identified");
  EXPECT_EQ(out.losses.value("tests_repeated", -1), 2);
  EXPECT_EQ(out.losses.value("record_gaps", -1), 2);
  EXPECT_EQ(out.losses.value("samples_lost", -1), 40 + 64);  // the last block's 40 and a middle block's 64
  EXPECT_EQ(out.losses.value("blocks_lost", -1), 2);
}

TEST(RecordGaps, LostFirstBlockIsAGapThoughTheBlocksReceivedAreConsecutive) {
  const std::string rig = testing::unique_rig_id("gap0");
  stand_in_rig stand_in(testing::test_lcm_url(), rig, {{0}, {0}, {0}});
  std::atomic<bool> stop{false};
  const auto out = run_campaign(one_relay_test(rig), testing::test_lcm_url(), nullptr, {}, stop);
  EXPECT_EQ(out.status, "failed");  // three tries, three gaps: at most two repeats
  EXPECT_NE(out.error.find("936 of 1000 samples"), std::string::npos) << out.error;
  EXPECT_EQ(out.losses.value("record_gaps", -1), 3);
  EXPECT_EQ(out.losses.value("tests_repeated", -1), 2);
}

}  // namespace
}  // namespace relayrig::rig
