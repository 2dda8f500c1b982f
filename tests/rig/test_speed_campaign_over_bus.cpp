// A speed-loop campaign through the whole multi-process rig (issue 8, item 1):
// plantsim with the EMA PMSM preset (noise, offsets and gain errors on) and the
// emulated controller as separate processes on the real UDP multicast bus, the
// campaign in this one. The current loop's gains are closed (a 60 degree
// design of that machine), the relay runs about w_0 = 50 rad/s, every design is
// validated by a speed step from w_0. Before the fix the speed loop's test
// record was numbered in plant steps while its samples were speed periods, and
// every speed-loop campaign ended in "a block was lost".
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cmath>
#include <numbers>

#include "rig/campaign.hpp"
#include "support/child_process.hpp"

namespace relayrig::rig {
namespace {

class SpeedCampaignOverBus : public ::testing::Test {
 protected:
  const std::string rig = testing::unique_rig_id("speed");
  const std::string url = testing::test_lcm_url();
  testing::child_process plant{{RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig, "--mode",
                                "lockstep", "--lcm-url", url}};
  testing::child_process ctrl{{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url}};
  std::atomic<bool> stop{false};
};

// +-2 A about i_q0: a speed oscillation of about +-20 rad/s about 50 rad/s, far
// above the resolver-difference estimate's noise (0.07 rad/s). With 1 A and one
// sample of inserted delay the oscillation lies between two whole periods
// (18.4 samples) and the noise makes it slip between patterns; with 2 samples
// (22) it slips now and then (its output's first-harmonic share then falls to
// 0.94, below the saturation check's 0.95); 3 and 4 samples lock to 28 and 32.
constexpr double kRelayA = 2.0;

TEST_F(SpeedCampaignOverBus, IdentifiesTheTrueSpeedLoopAndMeetsItsMarginsAboutTheOperatingSpeed) {
  campaign_request req = campaign_request::from_json({{"rig_id", rig},
                                                      {"loop", "speed"},
                                                      {"delays_samples", {3, 4}},
                                                      {"phase_margins_deg", {60.0}},
                                                      {"relay_amplitude", kRelayA},
                                                      {"speed_rad_s", 50.0},
                                                      {"inner_kp", 4.081249035267324},
                                                      {"inner_ki", 3516.5840931136904},
                                                      {"record_samples", 700},
                                                      {"validation_samples", 250}});
  const auto out = run_campaign(req, url, nullptr, {}, stop);
  ASSERT_EQ(out.status, "finished") << out.error;
  ASSERT_EQ(out.points.size(), 2u);
  for (const auto& p : out.points) {
    ASSERT_EQ(p["status"], "identified") << p.dump();
    ASSERT_TRUE(p["truth"].is_object()) << p.dump();
    // With the plant's noise on, the Fourier estimate is within the issue's
    // 2 % and 0.02 rad of the true sampled loop (measured: 0.2 %, 0.002 rad;
    // without noise 0.02 %, 0.0005 rad, tests/tuner/speed).
    const double mag = p["fourier"]["magnitude"].get<double>(), mag_true = p["truth"]["magnitude"].get<double>();
    EXPECT_NEAR(mag / mag_true, 1.0, 0.02) << p.dump();
    EXPECT_NEAR(p["fourier"]["phase"].get<double>(), p["truth"]["phase"].get<double>(), 0.02) << p.dump();
    // The relay ran about w_0 with i_q0 measured by the controller.
    EXPECT_NEAR(p["operating_point"]["iq0_a_measured"].get<double>(), p["operating_point"]["iq0_a_true"].get<double>(),
                0.02);
    const auto& d = p["designs"].at(0);
    ASSERT_TRUE(d.contains("kp")) << d.dump();
    std::printf("  delay %d: |P| %.5g (true %.5g), phase %.5f (true %.5f) rad; achieved %.2f deg; overshoot %.1f %% "
                "(predicted %.1f %%)\n",
                p["delay_samples"].get<int>(), mag, mag_true, p["fourier"]["phase"].get<double>(),
                p["truth"]["phase"].get<double>(), d.value("achieved_phase_margin_deg", 0.0),
                d.contains("validation") ? d["validation"].value("overshoot_pct", 0.0) : 0.0,
                d["predicted"].value("overshoot_pct", 0.0));
    // Achieved on the true model: within the 2 degrees of the request
    // (a 1 % point error moves the margin by at most 0.6 degrees; the
    // continuous PI of eqs. 16-17 against the firmware's Tustin PI at
    // w T_v ~ 0.3 rad by a few tenths).
    EXPECT_NEAR(d["achieved_phase_margin_deg"].get<double>(), 60.0, 2.0) << d.dump();
    ASSERT_TRUE(d["predicted"]["stable"].get<bool>());
    // The validation step ran from w_0 and stayed out of current saturation:
    // the step's peak |i_q* - i_q0| stays within the relay amplitude.
    ASSERT_TRUE(d.contains("validation")) << d.dump();
    const auto& v = d["validation"];
    EXPECT_GT(v["step_amplitude"].get<double>(), 0.0);
    EXPECT_LE(v["step_amplitude"].get<double>() * d["kp"].get<double>(), kSpeedStepKickShare * kRelayA + 1e-12);
    EXPECT_LT(v["peak_current_step_a"].get<double>(), kRelayA);
    // The measured overshoot follows the prediction (noise, the sensors'
    // errors and one sample of timing: within 5 points).
    EXPECT_NEAR(v["overshoot_pct"].get<double>(), d["predicted"]["overshoot_pct"].get<double>(), 5.0) << d.dump();
    EXPECT_LT(std::abs(v["final_error"].get<double>()), 0.1 * v["step_amplitude"].get<double>());
  }
}

TEST_F(SpeedCampaignOverBus, ASpeedLoopRequestWithoutAnOperatingSpeedIsRefusedNamingTheField) {
  nlohmann::json j{{"rig_id", rig}, {"loop", "speed"}, {"inner_kp", 4.0}};
  try {
    (void)campaign_request::from_json(j);
    FAIL() << "accepted a speed loop without speed_rad_s";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("speed_rad_s"), std::string::npos) << e.what();
  }
  for (const double bad : {0.0, -5.0}) {
    j["speed_rad_s"] = bad;
    EXPECT_THROW((void)campaign_request::from_json(j), std::invalid_argument) << bad;
  }
  // A typed request skips the parser: the campaign refuses it before anything moves.
  campaign_request req;
  req.rig_id = rig;
  req.loop = "speed";
  req.inner_kp = 4.0;
  req.speed_rad_s = std::nan("");
  const auto out = run_campaign(req, url, nullptr, {}, stop);
  EXPECT_EQ(out.status, "refused");
  EXPECT_NE(out.error.find("speed_rad_s"), std::string::npos) << out.error;
}

}  // namespace
}  // namespace relayrig::rig
