// Seed 1 (Wang et al. 2014) Tables 1 and 2 reproduced: plant 500/(s+250),
// T_s = 80 us, Tustin filter with T_f = T_s/0.3, phase margin 60 deg (Table 1).
// The printed values are copied here from the paper for comparison.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "tuner/campaign.hpp"
#include "tuner/nyquist_design.hpp"

namespace relayrig::tuner {
namespace {

constexpr double pi = std::numbers::pi;
constexpr double ts = 80e-6;
const first_order_plant seed_plant{500.0, 250.0, 0.0};

struct t1 {
  double tau_us, omega_hz, a, phi, omega_n_hz, zeta, ki_printed, kp;
  int period_samples;  // 1/(omega_hz T_s), rounded: what the simulation must give
};
constexpr t1 table1[] = {{80, 781.25, 0.1307, -1.8293, 886.9, 2.416, 1331, 7.383, 16},
                         {240, 520.83, 0.2052, -1.6377, 598.7, 1.360, 1606, 4.373, 24},
                         {400, 390.63, 0.2757, -1.5794, 436.3, 1.098, 1388, 3.157, 32},
                         {560, 312.50, 0.3491, -1.5588, 342.3, 0.971, 1164, 2.463, 40},
                         {720, 271.74, 0.4048, -1.4842, 300.9, 0.817, 1193, 2.024, 46}};
struct t2 {
  double pm_deg, omega_n_hz, zeta, ki_printed, kp;
};
constexpr t2 table2[] = {{60.0, 437.4, 1.097, 1388, 3.157},
                         {52.5, 470.1, 0.884, 1848, 2.897},
                         {45.0, 489.2, 0.703, 2409, 2.588},
                         {37.5, 513.9, 0.546, 3138, 2.234},
                         {30.0, 546.5, 0.406, 4161, 1.842}};
constexpr t1 table2_point = table1[2];  // tau = 400 us

relay_experiment_config seed_config(int delay_samples) {
  relay_experiment_config c;
  c.sample_time_s = ts;
  c.relay_amplitude = 5.0;
  c.loop_delay_samples = delay_samples;
  c.filter_tc_s = ts / 0.3;
  c.filter = loop_filter::tustin;
  return c;
}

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

// Eqs. 16-17 on the printed (omega, A, phi): the printed point has 4-5
// significant digits, which moves tan(...) and K_p by up to ~0.1 %; 0.2 % is the
// issue's bound and twice the largest deviation measured (0.12 %).
TEST(Seed1Table1, GainsFromPrintedPointMatchWithinPointTwoPercent) {
  for (const auto& r : table1) {
    const nyquist_point pt{2 * pi * r.omega_hz, r.a, r.phi};
    const auto d = design_pi_from_point(pt, 60.0 * pi / 180.0);
    ASSERT_TRUE(d.reachable);
    EXPECT_NEAR(d.gains.kp, r.kp, 0.002 * r.kp) << "tau " << r.tau_us;
    EXPECT_NEAR(1.0 / d.gains.ti_s, r.ki_printed, 0.002 * r.ki_printed) << "tau " << r.tau_us;
  }
}

TEST(Seed1Table2, GainsFromPrintedPointMatchWithinPointTwoPercent) {
  const nyquist_point pt{2 * pi * table2_point.omega_hz, table2_point.a, table2_point.phi};
  for (const auto& r : table2) {
    const auto d = design_pi_from_point(pt, r.pm_deg * pi / 180.0);
    ASSERT_TRUE(d.reachable);
    EXPECT_NEAR(d.gains.kp, r.kp, 0.002 * r.kp) << "pm " << r.pm_deg;
    EXPECT_NEAR(1.0 / d.gains.ti_s, r.ki_printed, 0.002 * r.ki_printed) << "pm " << r.pm_deg;
  }
}

// The periods are whole numbers of samples, so they must match exactly. The
// printed phi is eq. 13 at the printed omega (5 significant digits); our omega is
// 2 pi/(N T_s) exactly, and the printed phases sit 0.0008-0.0012 rad above eq. 13
// evaluated at it, inside the issue's +-0.002 rad.
TEST(Seed1Table1, SimulatedRelayPeriodsAndDescribingFunctionPhaseMatch) {
  for (const auto& r : table1) {
    const int m = static_cast<int>(std::lround(r.tau_us * 1e-6 / ts));
    const auto id = identify_by_relay(seed_plant, seed_config(m));
    ASSERT_TRUE(id.experiment.settled) << id.experiment.failure_reason;
    EXPECT_EQ(id.experiment.period_samples, r.period_samples) << "tau " << r.tau_us;
    EXPECT_EQ(id.experiment.half_period_samples * 2, r.period_samples);
    EXPECT_NEAR(id.describing_function.phase_rad, r.phi, 0.002) << "tau " << r.tau_us;
  }
}

// The printed A_omega is 4/pi times eq. 13 (design.md errata). Measured ratio of
// printed to 4/pi eq. 13 from our experiments: 0.987-1.007; the printed values
// scatter by that much (two rows above, three below), so 1.5 % is the bound.
TEST(Seed1Table1, PrintedAmplitudeIsFourOverPiTimesEq13) {
  for (const auto& r : table1) {
    const int m = static_cast<int>(std::lround(r.tau_us * 1e-6 / ts));
    const auto id = identify_by_relay(seed_plant, seed_config(m));
    ASSERT_TRUE(id.experiment.settled);
    EXPECT_NEAR(r.a / (4.0 / pi * id.describing_function.magnitude), 1.0, 0.015) << "tau " << r.tau_us;
  }
}

// zeta from eq. 6 with the printed K_i: printed to 3-4 digits, so rounding alone
// is up to 5e-4; measured worst 4e-4; bound 0.002 (issue).
TEST(Seed1Tables, ZetaFromEq6WithPrintedKiMatchesWithin0002) {
  for (const auto& r : table1) EXPECT_NEAR(printed_zeta_from_eq6(r.kp, r.ki_printed), r.zeta, 0.002);
  for (const auto& r : table2) EXPECT_NEAR(printed_zeta_from_eq6(r.kp, r.ki_printed), r.zeta, 0.002);
}

// Table 1's omega_n is the -3 dB bandwidth of Kp(1 + 1/(Ti s)) 500/(s+250)
// e^{-s Ts/2} with K_i = K_p/T_i. The bandwidth search is refined by bisection to
// 1e-14 relative, so the measured 0.02-0.8 % is the paper's (4-digit gains, a
// Simulink Bode read-off); bound 1 % (issue).
TEST(Seed1Table1, OmegaNIsTheMinus3dBBandwidthWithinOnePercent) {
  for (const auto& r : table1) {
    const auto bw = achieved_bandwidth_rad_s(printed_gains(r.kp, r.ki_printed), seed_plant, ts, 2 * pi * r.omega_hz);
    ASSERT_TRUE(bw.has_value());
    EXPECT_NEAR(*bw / (2 * pi), r.omega_n_hz, 0.01 * r.omega_n_hz) << "tau " << r.tau_us;
  }
}

// Table 2's omega_n departs from that definition as the margin falls (measured
// +0.5, -1.2, -1.1, -3.1, -7.0 %). Reported, and bounded at 8 % so that a change
// of the definition or of the loop shows up here.
TEST(Seed1Table2, OmegaNDeviationFromMinus3dBBandwidthIsReported) {
  double worst = 0.0;
  for (const auto& r : table2) {
    const auto bw =
        achieved_bandwidth_rad_s(printed_gains(r.kp, r.ki_printed), seed_plant, ts, 2 * pi * table2_point.omega_hz);
    ASSERT_TRUE(bw.has_value());
    const double dev = *bw / (2 * pi) / r.omega_n_hz - 1.0;
    RecordProperty("omega_n_deviation_pct_pm_" + std::to_string(static_cast<int>(r.pm_deg * 10)),
                   std::to_string(100.0 * dev));
    std::printf("Table 2 pm %.1f deg: printed omega_n %.1f Hz, -3 dB bandwidth %.1f Hz (%+.2f %%)\n", r.pm_deg,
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
  for (const auto& r : table1) {
    const int m = static_cast<int>(std::lround(r.tau_us * 1e-6 / ts));
    const auto id = identify_by_relay(seed_plant, seed_config(m));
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
