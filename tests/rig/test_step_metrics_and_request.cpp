// Step metrics follow their definitions on responses with a closed form; a
// campaign request names the field and value it refuses.
#include <gtest/gtest.h>

#include <cmath>

#include "rig/campaign.hpp"
#include "rig/step_metrics.hpp"

namespace relayrig::rig {
namespace {

TEST(StepMetrics, FirstOrderResponseHasNoOvershootAndKnownRiseAndSettling) {
  // y = r (1 - e^{-t/tau}): 10-90 % rise tau ln 9, 2 % settling tau ln 50.
  const double tau = 0.01, ts = 1e-5, r = 2.0;
  std::vector<double> y;
  for (int n = 0; n < 20000; ++n) y.push_back(r * (1.0 - std::exp(-n * ts / tau)));
  const auto m = measure_step(y, r, ts);
  EXPECT_NEAR(*m.overshoot_pct, 0.0, 1e-12);
  // Linear interpolation between samples: error O(ts^2/tau) ~ 1e-8 s.
  EXPECT_NEAR(*m.rise_time_s, tau * std::log(9.0), 1e-7);
  // Settling is reported at sample resolution: within one sample.
  EXPECT_NEAR(*m.settling_time_s, tau * std::log(50.0), ts);
  // IAE of r e^{-t/tau} over a long record: r tau.
  EXPECT_NEAR(m.iae, r * tau, r * ts);
}

TEST(StepMetrics, UnderdampedResponseOvershootMatchesTheSecondOrderFormula) {
  const double zeta = 0.4, wn = 100.0, ts = 1e-5;
  const double wd = wn * std::sqrt(1 - zeta * zeta), phi = std::acos(zeta);
  std::vector<double> y;
  for (int n = 0; n < 30000; ++n) {
    const double t = n * ts;
    y.push_back(1.0 - std::exp(-zeta * wn * t) * std::sin(wd * t + phi) / std::sqrt(1 - zeta * zeta));
  }
  const auto m = measure_step(y, 1.0, ts);
  const double expected = 100.0 * std::exp(-zeta * std::numbers::pi / std::sqrt(1 - zeta * zeta));
  EXPECT_NEAR(*m.overshoot_pct, expected, 1e-3);  // peak sampled within 1e-5 s of t_p: error ~ (wd ts)^2
}

TEST(StepMetrics, ResponseThatNeverSettlesHasNoSettlingTime) {
  std::vector<double> y(100, 0.5);
  const auto m = measure_step(y, 1.0, 1e-3);
  EXPECT_FALSE(m.settling_time_s);
  EXPECT_FALSE(m.rise_time_s);
}

TEST(CampaignRequest, BadFieldsAreRejectedNamingFieldAndValue) {
  using nlohmann::json;
  auto reason = [](const json& j) {
    try {
      campaign_request::from_json(j);
      return std::string("accepted");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
  };
  EXPECT_EQ(reason({{"rig_id", "a"}}), "accepted");
  EXPECT_EQ(reason(json::array()).rfind("request:", 0), 0u);
  EXPECT_EQ(reason({{"loop", "scalar"}}).rfind("rig_id:", 0), 0u);
  EXPECT_EQ(reason({{"rig_id", "a.b"}}).rfind("rig_id:", 0), 0u);
  EXPECT_NE(reason({{"rig_id", "a"}, {"phase_margins_deg", {60, 95}}}).find("95"), std::string::npos);
  EXPECT_EQ(reason({{"rig_id", "a"}, {"delays_samples", {1, 2.5}}}).rfind("delays_samples:", 0), 0u);
  EXPECT_EQ(reason({{"rig_id", "a"}, {"relay_amplitude", -1}}).rfind("relay_amplitude:", 0), 0u);
  EXPECT_EQ(reason({{"rig_id", "a"}, {"relay_amplitude", "5"}}).rfind("relay_amplitude:", 0), 0u);
  EXPECT_EQ(reason({{"rig_id", "a"}, {"bogus", 1}}), "bogus: unknown field");
  // A relay beyond the loop's own limit would identify the controller's clamp.
  EXPECT_EQ(reason({{"rig_id", "a"}, {"loop", "current_d"}, {"relay_amplitude", 1000}}).rfind("relay_amplitude:", 0), 0u);
  EXPECT_EQ(reason({{"rig_id", "a"}, {"loop", "current_q"}, {"relay_amplitude", 150}, {"relay_bias", 60}}).rfind(
                "relay_amplitude:", 0),
            0u);
  EXPECT_EQ(reason({{"rig_id", "a"}, {"loop", "current_d"}, {"relay_amplitude", 200}}), "accepted");  // = voltage_limit_v
  EXPECT_EQ(reason({{"rig_id", "a"}, {"loop", "speed"}, {"inner_kp", 1}, {"relay_amplitude", 25}}).rfind(
                "relay_amplitude:", 0),
            0u);  // above current_limit_a = 20 A
  EXPECT_EQ(reason({{"rig_id", "a"}, {"loop", "speed"}}).rfind("inner_kp:", 0), 0u);
  // Relay auto-ranging's target: a positive size of the oscillation.
  EXPECT_EQ(reason({{"rig_id", "a"}, {"relay_target_amplitude", 2.0}}), "accepted");
  EXPECT_EQ(reason({{"rig_id", "a"}, {"relay_target_amplitude", 0}}).rfind("relay_target_amplitude: expected a value in (0", 0),
            0u);
  EXPECT_EQ(reason({{"rig_id", "a"}, {"relay_target_amplitude", "big"}}).rfind("relay_target_amplitude:", 0), 0u);
  // Seed 2's designs: a damping ratio and one way to say omega_n, each named by its index.
  const auto lambert = [&](const json& specs) { return reason({{"rig_id", "a"}, {"lambert_w", specs}}); };
  EXPECT_EQ(lambert(json::parse(R"([{"zeta": 0.7, "omega_n_dead_time": 0.2}, {"zeta": 1, "omega_n_rad_s": 2000}])")),
            "accepted");
  EXPECT_EQ(lambert(json::parse(R"({"zeta": 0.7})")).rfind("lambert_w: expected an array", 0), 0u);
  EXPECT_EQ(lambert(json::parse(R"([{"omega_n_rad_s": 2000}])")).rfind("lambert_w[0].zeta:", 0), 0u);
  EXPECT_EQ(lambert(json::parse(R"([{"zeta": 0.7, "omega_n_dead_time": 0.2}, {"zeta": -1, "omega_n_rad_s": 1}])")),
            "lambert_w[1].zeta: expected a value in (0, 10], got -1");
  EXPECT_EQ(lambert(json::parse(R"([{"zeta": 0.7}])")).rfind("lambert_w[0]: expected one of omega_n_rad_s", 0), 0u);
  EXPECT_EQ(lambert(json::parse(R"([{"zeta": 0.7, "omega_n_rad_s": 1, "omega_n_dead_time": 0.2}])"))
                .rfind("lambert_w[0]: expected one of", 0),
            0u);
  EXPECT_EQ(lambert(json::parse(R"([{"zeta": 0.7, "omega_n_rad_s": "fast"}])")).rfind("lambert_w[0].omega_n_rad_s:", 0),
            0u);
  EXPECT_EQ(lambert(json::parse(R"([{"zeta": 0.7, "wn": 3}])")), "lambert_w[0].wn: unknown field");
  // What is accepted is what to_json reports back.
  const auto r = campaign_request::from_json(
      {{"rig_id", "a"}, {"delays_samples", {2, 4}}, {"estimator", "df"}, {"relay_target_amplitude", 2.5},
       {"lambert_w", json::parse(R"([{"zeta": 0.7, "omega_n_dead_time": 0.2}, {"zeta": 1, "omega_n_rad_s": 2000}])")}});
  EXPECT_EQ(r.lambert_w.size(), 2u);
  EXPECT_EQ(campaign_request::from_json(r.to_json()).to_json(), r.to_json());
}

TEST(CampaignRequest, SmithEntriesAreLambertWsAndTheSpeedLoopIsRefusedSayingWhy) {
  using nlohmann::json;
  const auto reason = [](const json& j) {
    try {
      campaign_request::from_json(j);
      return std::string("accepted");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
  };
  const json specs = json::parse(R"([{"zeta": 0.7, "omega_n_dead_time": 0.3}, {"zeta": 1, "omega_n_rad_s": 3000}])");
  for (const char* loop : {"scalar", "current_d", "current_q"})
    EXPECT_EQ(reason({{"rig_id", "a"}, {"loop", loop}, {"smith", specs}}), "accepted") << loop;
  // The same entries as lambert_w, named by their index under "smith".
  EXPECT_EQ(reason({{"rig_id", "a"}, {"smith", json::parse(R"([{"zeta": 0.7, "omega_n_dead_time": 0.3}, {"zeta": 0}])")}}),
            "smith[1].zeta: expected a value in (0, 10], got 0");
  EXPECT_EQ(reason({{"rig_id", "a"}, {"smith", json::parse(R"([{"zeta": 0.7}])")}}).rfind("smith[0]: expected one of", 0),
            0u);
  EXPECT_EQ(reason({{"rig_id", "a"}, {"smith", 3}}).rfind("smith: expected an array", 0), 0u);
  EXPECT_EQ(reason({{"rig_id", "a"}, {"smith", json::parse(R"([{"zeta": 0.7, "omega_n_h": 3}])")}}),
            "smith[0].omega_n_h: unknown field");
  // The speed loop: refused, and the reason says why.
  const std::string speed =
      reason({{"rig_id", "a"}, {"loop", "speed"}, {"inner_kp", 1}, {"speed_rad_s", 50}, {"smith", specs}});
  EXPECT_EQ(speed.rfind("smith: the Smith predictor is not for the speed loop: its plant is an integrator", 0), 0u) << speed;
  EXPECT_NE(speed.find("steady speed error under any load torque"), std::string::npos) << speed;
  // Round trip.
  const auto r = campaign_request::from_json({{"rig_id", "a"}, {"loop", "current_q"}, {"smith", specs},
                                              {"lambert_w", json::parse(R"([{"zeta": 1, "omega_n_dead_time": 0.3}])")}});
  ASSERT_EQ(r.smith.size(), 2u);
  EXPECT_EQ(r.smith[1].omega_n_rad_s, 3000.0);
  EXPECT_EQ(r.to_json()["smith"], specs);
  EXPECT_EQ(campaign_request::from_json(r.to_json()).to_json(), r.to_json());
}

}  // namespace
}  // namespace relayrig::rig
