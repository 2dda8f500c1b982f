// Seed 1 (Wang et al. 2014) Tables 1 and 2 reproduced: plant 500/(s+250),
// T_s = 80 us, Tustin filter with T_f = T_s/0.3, phase margin 60 deg (Table 1).
// The printed values are copied here from the paper for comparison.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "tuner/campaign.hpp"
#include "tuner/nyquist_design.hpp"
#include "tuner/relay_seed1_tables.hpp"

namespace relayrig::tuner {
namespace {

constexpr double pi = std::numbers::pi;
constexpr double ts = seed1::sample_time_s;
const first_order_plant seed_plant = seed1::plant;
constexpr auto table2_point = seed1::table1[2];  // tau = 400 us

// The periods the simulation must give: 1/(omega_hz T_s) of the printed omega, rounded.
constexpr int printed_periods[] = {16, 24, 32, 40, 46};

int delay_samples(const seed1::table1_row& r) { return static_cast<int>(std::lround(r.tau_us * 1e-6 / ts)); }

pi_gains printed_gains(double kp, double ki_printed) {
  // The printed "K_i" is 1/T_i; the loop's integral gain is K_p/T_i.
  pi_gains g;
  g.kp = kp;
  g.ti_s = 1.0 / ki_printed;
  g.ki = kp / g.ti_s;
  return g;
}

double printed_zeta_from_eq6(double kp, double ki_printed) {
  // seed 1 eq. 6 evaluated as the paper did, with K_i = 1/T_i.
  return (seed_plant.p + kp * seed_plant.k) / (2.0 * std::sqrt(ki_printed * seed_plant.k));
}

// Eqs. 16-17 on the printed (omega, A, phi). The printed point is rounded to 4-5
// digits and the paper evidently computed from unrounded values: measured
// deviations up to 0.12 % (Table 1) and 0.17 % (Table 2, growing as phi_m falls);
// the bound is the 0.2 %.
TEST(Seed1Table1, GainsFromPrintedPointMatchWithinPointTwoPercent) {
  for (const auto& r : seed1::table1) {
    const nyquist_point pt{2 * pi * r.omega_hz, r.a_omega, r.phi_omega_rad};
    const auto d = design_pi_from_point(pt, 60.0 * pi / 180.0);
    ASSERT_TRUE(d.reachable);
    EXPECT_NEAR(d.gains.kp, r.kp, 0.002 * r.kp) << "tau " << r.tau_us;
    EXPECT_NEAR(1.0 / d.gains.ti_s, r.ki_printed, 0.002 * r.ki_printed) << "tau " << r.tau_us;
  }
}

TEST(Seed1Table2, GainsFromPrintedPointMatchWithinPointTwoPercent) {
  const nyquist_point pt{2 * pi * table2_point.omega_hz, table2_point.a_omega, table2_point.phi_omega_rad};
  for (const auto& r : seed1::table2) {
    const auto d = design_pi_from_point(pt, r.phase_margin_deg * pi / 180.0);
    ASSERT_TRUE(d.reachable);
    EXPECT_NEAR(d.gains.kp, r.kp, 0.002 * r.kp) << "pm " << r.phase_margin_deg;
    EXPECT_NEAR(1.0 / d.gains.ti_s, r.ki_printed, 0.002 * r.ki_printed) << "pm " << r.phase_margin_deg;
  }
}

// The periods are whole numbers of samples, so they must match exactly. The
// printed phi is eq. 13 at the printed omega (5 significant digits); our omega is
// 2 pi/(N T_s) exactly, and the printed phases sit 0.0008-0.0012 rad above eq. 13
// evaluated at it, inside the issue's +-0.002 rad.
TEST(Seed1Table1, SimulatedRelayPeriodsAndDescribingFunctionPhaseMatch) {
  for (const auto& r : seed1::table1) {
    const int m = delay_samples(r);
    const auto id = identify_by_relay(seed_plant, seed1::relay_config(m));
    ASSERT_TRUE(id.experiment.settled) << id.experiment.failure_reason;
    const int period = printed_periods[&r - seed1::table1];
    EXPECT_EQ(id.experiment.period_samples, period) << "tau " << r.tau_us;
    EXPECT_EQ(id.experiment.half_period_samples * 2, period);
    EXPECT_NEAR(id.describing_function.phase_rad, r.phi_omega_rad, 0.002) << "tau " << r.tau_us;
  }
}

// The printed A_omega is 4/pi times eq. 13 (errata). Measured ratio of printed
// to 4/pi eq. 13 from our experiments: 0.993-1.013, scattered both ways (not a
// second factor), so the bound is 1.5 %.
TEST(Seed1Table1, PrintedAmplitudeIsFourOverPiTimesEq13) {
  for (const auto& r : seed1::table1) {
    const int m = delay_samples(r);
    const auto id = identify_by_relay(seed_plant, seed1::relay_config(m));
    ASSERT_TRUE(id.experiment.settled);
    EXPECT_NEAR(r.a_omega / (4.0 / pi * id.describing_function.magnitude), 1.0, 0.015) << "tau " << r.tau_us;
  }
}

// zeta from eq. 6 with the printed K_i: zeta is printed to 3 decimals (rounding
// 5e-4) from rounded K_p and K_i; measured worst 5.5e-4; bound 0.002 (issue).
TEST(Seed1Tables, ZetaFromEq6WithPrintedKiMatchesWithin0002) {
  for (const auto& r : seed1::table1) EXPECT_NEAR(printed_zeta_from_eq6(r.kp, r.ki_printed), r.zeta, 0.002);
  for (const auto& r : seed1::table2) EXPECT_NEAR(printed_zeta_from_eq6(r.kp, r.ki_printed), r.zeta, 0.002);
}

// Table 1's omega_n is the -3 dB bandwidth of Kp(1 + 1/(Ti s)) 500/(s+250)
// e^{-s Ts/2} with K_i = K_p/T_i. The bandwidth search is refined by bisection to
// 1e-14 relative, so the measured 0.02-0.8 % is the paper's (4-digit gains, a
// Simulink Bode read-off); bound 1 % (issue).
TEST(Seed1Table1, OmegaNIsTheMinus3dBBandwidthWithinOnePercent) {
  for (const auto& r : seed1::table1) {
    const auto bw = equivalent_bandwidth_rad_s(printed_gains(r.kp, r.ki_printed), seed_plant, ts, 2 * pi * r.omega_hz);
    ASSERT_TRUE(bw.has_value());
    EXPECT_NEAR(*bw / (2 * pi), r.omega_n_hz, 0.01 * r.omega_n_hz) << "tau " << r.tau_us;
  }
}

// Table 2's omega_n departs from that definition as the margin falls (measured
// +0.5, -1.2, -1.1, -3.1, -7.0 %). Reported, and bounded at 8 % so that a change
// of the definition or of the loop shows up here.
TEST(Seed1Table2, OmegaNDeviationFromMinus3dBBandwidthIsReported) {
  double worst = 0.0;
  for (const auto& r : seed1::table2) {
    const auto bw =
        equivalent_bandwidth_rad_s(printed_gains(r.kp, r.ki_printed), seed_plant, ts, 2 * pi * table2_point.omega_hz);
    ASSERT_TRUE(bw.has_value());
    const double dev = *bw / (2 * pi) / r.omega_n_hz - 1.0;
    RecordProperty("omega_n_deviation_pct_pm_" + std::to_string(static_cast<int>(r.phase_margin_deg * 10)),
                   std::to_string(100.0 * dev));
    std::printf("Table 2 pm %.1f deg: printed omega_n %.1f Hz, -3 dB bandwidth %.1f Hz (%+.2f %%)\n", r.phase_margin_deg,
                r.omega_n_hz, *bw / (2 * pi), 100.0 * dev);
    worst = std::max(worst, std::abs(dev));
  }
  EXPECT_LT(worst, 0.08);
  EXPECT_GT(worst, 0.05);  // the discrepancy is real: if it vanished, the definition changed
}

// The paper's describing-function designs miss the requested 60 deg by a few
// degrees (errata); the first-harmonic designs from the same experiments meet it.
TEST(Seed1Table1, FourierDesignsMeetSixtyDegreesWhereDescribingFunctionDesignsMiss) {
  double worst_df = 0.0;
  for (const auto& r : seed1::table1) {
    const int m = delay_samples(r);
    const auto id = identify_by_relay(seed_plant, seed1::relay_config(m));
    const auto fourier = design_and_verify(id, nyquist_estimator::fourier, 60.0, seed_plant);
    ASSERT_TRUE(fourier.achieved_phase_margin_deg.has_value());
    EXPECT_NEAR(*fourier.achieved_phase_margin_deg, 60.0, 0.5);
    const auto df = design_and_verify(id, nyquist_estimator::describing_function, 60.0, seed_plant);
    ASSERT_TRUE(df.achieved_phase_margin_deg.has_value());
    worst_df = std::max(worst_df, std::abs(*df.achieved_phase_margin_deg - 60.0));
  }
  EXPECT_GT(worst_df, 1.0);
}

}  // namespace
}  // namespace relayrig::tuner
