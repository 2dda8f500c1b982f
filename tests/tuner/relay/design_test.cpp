// PI design from a Nyquist point: the geometric property it promises, its
// reachable window, the achieved phase margin of designs from simulated relay
// tests, and the CLI's exit codes for unreachable and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>

#include "cli_runner.hpp"
#include "tuner/campaign.hpp"
#include "tuner/nyquist_design.hpp"

namespace relayrig::tuner {
namespace {

constexpr double pi = std::numbers::pi;
constexpr double deg = pi / 180.0;

// seed 1 eq. 15: C(j w) P(j w) = e^{j(-pi + phi_m)}, to rounding (1e-12).
TEST(NyquistDesign, MovesThePointOntoTheUnitCircleAtTheRequestedMargin) {
  for (double phase : {-2.9, -2.0, -1.6, -1.2, -0.4})
    for (double pm_deg : {15.0, 30.0, 45.0, 60.0, 75.0}) {
      const nyquist_point pt{1234.0, 0.37, phase};
      const auto d = design_pi_from_point(pt, pm_deg * deg);
      if (!d.reachable) continue;
      const std::complex<double> s{0.0, pt.omega_rad_s};
      const auto loop = d.gains.kp * (1.0 + 1.0 / (d.gains.ti_s * s)) * pt.value();
      EXPECT_NEAR(std::abs(loop), 1.0, 1e-12);
      EXPECT_NEAR(std::remainder(std::arg(loop) - (-pi + pm_deg * deg), 2 * pi), 0.0, 1e-12);
      EXPECT_DOUBLE_EQ(d.gains.ki, d.gains.kp / d.gains.ti_s);  // not the paper's 1/T_i
    }
}

TEST(NyquistDesign, ReachableExactlyInsideTheWindow) {
  const double pm = 40.0 * deg;
  const double lo = -pi + pm, hi = -pi / 2 + pm;
  EXPECT_FALSE(design_pi_from_point({100.0, 1.0, lo - 1e-9}, pm).reachable);
  EXPECT_TRUE(design_pi_from_point({100.0, 1.0, lo + 1e-6}, pm).reachable);
  EXPECT_TRUE(design_pi_from_point({100.0, 1.0, hi - 1e-6}, pm).reachable);
  EXPECT_FALSE(design_pi_from_point({100.0, 1.0, hi + 1e-9}, pm).reachable);
  const auto d = design_pi_from_point({100.0, 1.0, 0.1}, pm);
  EXPECT_NEAR(d.phase_min_rad, lo, 1e-15);
  EXPECT_NEAR(d.phase_max_rad, hi, 1e-15);
  // The same phase one turn lower (phase in (-2 pi, 0]) is the same point.
  EXPECT_TRUE(design_pi_from_point({100.0, 1.0, lo + 0.3 - 2 * pi}, pm).reachable);
}

TEST(NyquistDesign, Eq6PredictionOnAKnownLoop) {
  // k/(s+p) with K_p, K_i: s^2 + (p + K_p k) s + K_i k.
  const auto pr = predict_second_order(pi_gains::from_kp_ti(2.0, 0.5), 3.0, 1.0);  // K_i = 4
  EXPECT_NEAR(pr.omega_n_rad_s, std::sqrt(12.0), 1e-15);
  EXPECT_NEAR(pr.zeta, 7.0 / (2.0 * std::sqrt(12.0)), 1e-15);
  EXPECT_NEAR(pr.paper_rise_time_s, 3.0 * pr.zeta / pr.omega_n_rad_s, 1e-15);
}

struct grid_plant {
  first_order_plant plant;
  double ts;
};

// Plants with p T_s <= 0.05, with and without dead time (fractional too).
std::vector<grid_plant> property_plants() {
  return {{{500.0, 250.0, 0.0}, 80e-6},  {{1000.0, 0.0, 0.0}, 1e-4},     {{200.0, 500.0, 2.5e-4}, 1e-4},
          {{50.0, 12.5, 0.0}, 4e-3},     {{4.0, 0.01, 5.3e-3}, 4e-3},    {{1e4, 100.0, 0.7e-4}, 1e-4}};
}

// For every reachable (M, phi_m) with M >= 1 the Fourier design achieves the
// margin on the exact sampled loop (tuner/true_loop.hpp) to within the Tustin
// integrator's warping: the design (eqs. 16-17) is exact for a continuous PI on
// the sampled plant's point, which the Fourier estimate gives exactly; the
// firmware's Tustin PI has K_i/(j w') at w' = (2/T_s) tan(w T_s/2) > w, so its
// phase lags less by delta = atan(K_i/(K_p w)) - atan(K_i/(K_p w')). What is left
// once delta is accounted for is the crossover's shift with |C| (measured
// 0.084 deg over these 543 pairs); delta itself reaches 0.66 deg.
TEST(AchievedMargin, FourierDesignsMeetTheRequestedMarginUpToTheTustinWarping) {
  int reachable = 0, unreachable = 0;
  double worst = 0.0, worst_df = 0.0, worst_warp = 0.0;
  for (const auto& gp : property_plants()) {
    for (int m = 1; m <= 12; ++m) {
      relay_experiment_config cfg;
      cfg.sample_time_s = gp.ts;
      cfg.relay_amplitude = 1.0;
      cfg.loop_delay_samples = m;
      cfg.filter_tc_s = gp.ts / 0.3;
      const auto id = identify_by_relay(gp.plant, cfg);
      ASSERT_TRUE(id.experiment.settled) << id.experiment.failure_reason;
      for (double pm = 10.0; pm < 90.0; pm += 10.0) {
        const auto row = design_and_verify(id, nyquist_estimator::fourier, pm, gp.plant);
        if (!row.design.reachable) {
          ++unreachable;
          continue;
        }
        ++reachable;
        ASSERT_TRUE(row.achieved_phase_margin_deg.has_value());
        const double w = id.experiment.omega_rad_s, kp = row.design.gains.kp, ki = row.design.gains.ki;
        const double w_tustin = 2.0 / gp.ts * std::tan(w * gp.ts / 2.0);
        const double delta = (std::atan(ki / (kp * w)) - std::atan(ki / (kp * w_tustin))) * 180.0 / pi;
        const double err = std::abs(*row.achieved_phase_margin_deg - pm - delta);
        EXPECT_LT(err, 0.15) << "k " << gp.plant.k << " p " << gp.plant.p << " M " << m << " pm " << pm;
        worst = std::max(worst, err);
        worst_warp = std::max(worst_warp, std::abs(delta));
        const auto df = design_and_verify(id, nyquist_estimator::describing_function, pm, gp.plant);
        if (df.achieved_phase_margin_deg) worst_df = std::max(worst_df, std::abs(*df.achieved_phase_margin_deg - pm));
      }
    }
  }
  std::printf("achieved margin: %d reachable pairs, worst Fourier error %.3f deg beyond the Tustin warping (at most "
              "%.3f deg), worst DF error %.2f deg; %d unreachable\n",
              reachable, worst, worst_warp, worst_df, unreachable);
  RecordProperty("worst_fourier_margin_error_deg", std::to_string(worst));
  RecordProperty("worst_df_margin_error_deg", std::to_string(worst_df));
  EXPECT_GT(reachable, 100);
  EXPECT_GT(unreachable, 10);
}

std::string plant_args(const first_order_plant& p) {
  std::ostringstream s;
  s.precision(17);
  s << "--k " << p.k << " --p " << p.p << " --dead-time " << p.dead_time_s;
  return s.str();
}

// Unreachable pairs exit 3 with the reachable range on stderr.
TEST(RelaySimCli, UnreachablePairsExitThree) {
  int checked = 0;
  for (const auto& gp : property_plants()) {
    for (int m : {1, 4, 12}) {
      relay_experiment_config cfg;
      cfg.sample_time_s = gp.ts;
      cfg.loop_delay_samples = m;
      cfg.filter_tc_s = gp.ts / 0.3;
      const auto id = identify_by_relay(gp.plant, cfg);
      for (double pm : {10.0, 50.0, 80.0}) {
        if (design_pi_from_point(id.fourier, pm * deg).reachable) continue;
        std::ostringstream args;
        args.precision(17);
        args << "relay-sim " << plant_args(gp.plant) << " --ts " << gp.ts << " --relay 1 --delay-samples " << m
             << " --filter-tc " << gp.ts / 0.3 << " --phase-margin " << pm << " --estimator fourier";
        const auto r = test::run_tuner(args.str());
        EXPECT_EQ(r.exit_code, 3) << args.str();
        EXPECT_EQ(r.err.rfind("error: --phase-margin: margin unreachable", 0), 0u) << r.err;
        EXPECT_TRUE(r.out.empty());
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 3);
}

TEST(RelaySimCli, ReachablePairPrintsTheContractKeys) {
  const auto r = test::run_tuner(
      "relay-sim --k 500 --p 250 --ts 80e-6 --relay 5 --delay-samples 5 --filter-tc 2.6666666666666667e-4 "
      "--phase-margin 60 --estimator df");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* key : {"\"half_period_samples\": 16", "\"period_samples\": 32", "\"omega\"", "\"amplitude\"",
                          "\"nyquist\"", "\"true\"", "\"kp\"", "\"ti\"", "\"ki\"", "\"achieved\"", "\"phase_margin_deg\""})
    EXPECT_NE(r.out.find(key), std::string::npos) << key;
}

TEST(RelayCli, BadInputExitsTwoNamingTheFlag) {
  const std::string sim = "relay-sim --k 500 --p 250 --ts 80e-6 --relay 5 --filter-tc 1e-4 --phase-margin 60 ";
  struct bad {
    std::string args, flag;
  };
  for (const bad& b : std::vector<bad>{
           {sim + "--delay-samples 2.5", "--delay-samples"},
           {sim + "--delay-samples -1", "--delay-samples"},
           {sim + "--delay-samples abc", "--delay-samples"},
           {sim + "--delay-samples 1025", "--delay-samples"},  // beyond the firmware's delay line
           {sim + "--delay-samples 1 --dead-time 0.1", "--dead-time"},  // 1250 samples of plant dead time
           {"relay-sim --k 500 --p 250 --ts 80e-6 --relay 5 --filter-tc -1e-4 --phase-margin 60 --delay-samples 1",
            "--filter-tc"},
           {"relay-sim --k 500 --p 250 --ts 80e-6 --relay 5 --filter-tc 1e-4 --phase-margin 90 --delay-samples 1",
            "--phase-margin"},
           {"relay-sim --k 500 --p 250 --km 2 --tm 0.004 --ts 80e-6 --relay 5 --filter-tc 1e-4 --phase-margin 60 "
            "--delay-samples 1",
            "--k/--p and --km/--tm"},
           {"relay-sim --km 2 --tm -0.004 --ts 80e-6 --relay 5 --filter-tc 1e-4 --phase-margin 60 --delay-samples 1",
            "--tm"},
           {"relay-design --omega 1000 --amplitude 1 --relay 1 --delay 0 --phase-margin 60", "--filter-tc"},
           {"relay-design --omega 1e3x --amplitude 1 --relay 1 --delay 0 --filter-tc 0 --phase-margin 60", "--omega"},
       }) {
    const auto r = test::run_tuner(b.args);
    EXPECT_EQ(r.exit_code, 2) << b.args;
    EXPECT_EQ(r.err.rfind("error: " + b.flag + ":", 0), 0u) << b.args << " -> " << r.err;
  }
}

// A plant with negative gain never makes the relay input change sign: exit 3.
TEST(RelaySimCli, NoOscillationExitsThree) {
  const auto r = test::run_tuner(
      "relay-sim --k -500 --p 250 --ts 80e-6 --relay 5 --delay-samples 1 --filter-tc 1e-4 --phase-margin 60 "
      "--max-samples 20000");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("never changed sign"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace relayrig::tuner
