// A tuning campaign through the whole multi-process rig: plantsim (seed 1's
// first-order plant 500/(s+250) at 80 us) and the emulated controller as
// separate processes on the real UDP multicast bus, the campaign in this one.
// What the rig identifies must be what the tuner's own simulation of the same
// sampled experiment identifies.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <numbers>

#include "rig/campaign.hpp"
#include "support/child_process.hpp"
#include "tuner/campaign.hpp"

namespace relayrig::rig {
namespace {

using namespace std::chrono_literals;

class CampaignOverBus : public ::testing::Test {
 protected:
  const std::string rig = testing::unique_rig_id("campaign");
  const std::string url = testing::test_lcm_url();
  testing::child_process plant{{RELAYRIG_PLANTSIM, "run", "--preset", "seed1-first-order", "--rig-id", rig, "--mode",
                                "lockstep", "--lcm-url", url}};
  testing::child_process ctrl{{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url}};
  std::atomic<bool> stop{false};
};

TEST_F(CampaignOverBus, ReproducesSeed1Table1PeriodsAndTheTunersSimulation) {
  campaign_request req;
  req.rig_id = rig;
  req.delays_samples = {1, 3, 5, 7, 9};
  req.phase_margins_deg = {60.0};
  req.validate = false;
  std::vector<std::string> events;
  campaign_observer obs;
  obs.on_event = [&](const std::string& kind, int, const nlohmann::json&) { events.push_back(kind); };
  const auto out = run_campaign(req, url, nullptr, obs, stop);
  ASSERT_EQ(out.status, "finished") << out.error;
  ASSERT_EQ(out.points.size(), 5u);

  // Seed 1 Table 1: 781.25, 520.83, 390.63, 312.50, 271.74 Hz = periods of 16..46 samples at 80 us.
  const int periods[] = {16, 24, 32, 40, 46};
  const tuner::first_order_plant plant{500.0, 250.0, 0.0};
  for (int i = 0; i < 5; ++i) {
    const auto& p = out.points[static_cast<std::size_t>(i)];
    ASSERT_EQ(p["status"], "identified") << p.dump();
    EXPECT_DOUBLE_EQ(p["period_samples"].get<double>(), periods[i]);
    // The same experiment simulated inside the tuner: the sample sequences are
    // the same, so the Fourier estimates agree to rounding (1e-9 relative).
    tuner::relay_experiment_config cfg;
    cfg.sample_time_s = 80e-6;
    cfg.relay_amplitude = req.relay_amplitude;
    cfg.loop_delay_samples = req.delays_samples[static_cast<std::size_t>(i)];
    cfg.filter_tc_s = 80e-6 / 0.3;
    const auto sim = tuner::identify_by_relay(plant, cfg);
    ASSERT_TRUE(sim.experiment.settled);
    EXPECT_NEAR(p["fourier"]["magnitude"].get<double>(), sim.fourier.magnitude, 1e-9 * sim.fourier.magnitude);
    EXPECT_NEAR(p["fourier"]["phase"].get<double>(), sim.fourier.phase_rad, 1e-9);
    EXPECT_NEAR(p["omega_rad_s"].get<double>(), 2 * std::numbers::pi / (periods[i] * 80e-6), 1e-6);
    ASSERT_TRUE(p.contains("kp"));
  }
  EXPECT_EQ(events.front(), "campaign_started");
  EXPECT_EQ(events.back(), "campaign_finished");
  EXPECT_EQ(std::count(events.begin(), events.end(), "point_identified"), 5);
}

TEST_F(CampaignOverBus, DesignsValidatedByAStepTestOnTheRigMeetTheirPrediction) {
  campaign_request req;
  req.rig_id = rig;
  req.delays_samples = {5};
  req.phase_margins_deg = {60.0, 30.0};
  req.validate = true;
  req.validation_samples = 2000;
  const auto out = run_campaign(req, url, nullptr, {}, stop);
  ASSERT_EQ(out.status, "finished") << out.error;
  const auto& designs = out.points.at(0).at("designs");
  ASSERT_EQ(designs.size(), 2u);
  const double os60 = designs[0]["validation"]["overshoot_pct"].get<double>();
  const double os30 = designs[1]["validation"]["overshoot_pct"].get<double>();
  // Less phase margin, less damping (seed 1 section 3.3 (3), Fig. 12).
  EXPECT_GT(os30, os60);
  // Integral action: the step settles to the reference within the record.
  EXPECT_LT(std::abs(designs[0]["validation"]["final_error"].get<double>()), 0.02);
}

TEST_F(CampaignOverBus, MissingControllerIsReportedNotHung) {
  ctrl.terminate();
  ctrl.wait(5s);
  campaign_request req;
  req.rig_id = rig;
  req.delays_samples = {5};
  const auto t0 = std::chrono::steady_clock::now();
  const auto out = run_campaign(req, url, nullptr, {}, stop);
  EXPECT_EQ(out.status, "failed");
  EXPECT_NE(out.error.find("rig ctrl"), std::string::npos) << out.error;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 30s);
}

// A realtime plant (paced by the wall clock) and `rig ctrl --realtime`: the
// sensors and actuation travel on the bus's port + 1, the controller's test
// record on the bus's own port, where the campaign reads it. One delay of the
// PMSM's d-axis current loop: its record arrives whole and is analysed, and the
// rig is de-energised. What the analysis finds is not asserted here: in
// realtime a late answer holds the last command for a period, which changes the
// relay loop's delay, and how often that happens is the host's load (on the
// idle machine the point is identified and the design is 0.08 deg off its
// margin; beside other tests, SCHED_OTHER, the relay was judged saturated, or
// not settled, by late commands, and nothing designed on it). Campaigns meant to be exact run in
// lockstep, where the margin is asserted (tests above).
TEST(CampaignOverBusRealtime, TunesTheCurrentLoopOfARealtimePlantAgainstARealtimeController) {
  const std::string rig = testing::unique_rig_id("campaign-rt");
  const std::string url = testing::test_lcm_url();
  // SCHED_OTHER and no pinning: a test must not take its neighbours' CPUs (docs/realtime.md, "Defaults").
  testing::child_process ctrl{{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url, "--realtime", "--rt-priority",
                               "0", "--rt-cpu", "-1"}};
  testing::child_process plant{{RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig, "--mode",
                                "realtime", "--lcm-url", url, "--rt-priority", "0", "--rt-cpu", "-1"}};
  std::atomic<bool> stop{false};
  campaign_request req;
  req.rig_id = rig;
  req.loop = "current_d";
  req.delays_samples = {3};
  req.phase_margins_deg = {60.0};
  req.relay_amplitude = 10.0;
  const auto out = run_campaign(req, url, nullptr, {}, stop);
  ASSERT_EQ(out.status, "finished") << out.error;
  ASSERT_EQ(out.points.size(), 1u);
  const auto& p = out.points[0];
  // A record that never came would have failed the campaign ("test record ...
  // incomplete"); it came whole, and the analysis gave its verdict on it.
  EXPECT_EQ(p.value("experiment_retries", -1), 0) << p.dump();
  EXPECT_EQ(p.value("sample_time_s", 0.0), 80e-6) << p.dump();
  ASSERT_TRUE(p["status"].is_string()) << p.dump();
  RecordProperty("point_status", p["status"].get<std::string>());
  EXPECT_EQ(out.de_energised.value("inverter_off", false), true) << out.de_energised.dump();
}

}  // namespace
}  // namespace relayrig::rig
