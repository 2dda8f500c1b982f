// Seed 2 (Gerov and Jovanovic) Tables I-IV recomputed: plant K_m = 1, T_m = 4,
// h = 1. Gains to the printed digits (half a unit of the last printed digit),
// IAE/ISE within 0.5 %, Table IV's Ts, Tr, Mp to the printed digits; the two
// errata asserted as such.
#include <gtest/gtest.h>

#include <cmath>

#include "tuner/closed_loop.hpp"
#include "tuner/pole_placement.hpp"
#include "tuner/smith.hpp"

namespace relayrig::tuner {
namespace {

const first_order_plant kSeed2 = first_order_plant::from_gain_and_time_constant(1.0, 4.0, 1.0);

// A printed value with `decimals` digits after the point holds anything within
// half a unit of its last digit.
double printed_tolerance(int decimals) { return 0.5 * std::pow(10.0, -decimals); }

// IAE/ISE: the paper's simulation (Simulink with its own solver and step) is
// not specified; 0.5 % covers the 0.1-0.3 % we see, while an error in the
// metric definitions (horizon, disturbance, settling reference) moves them by
// several per cent.
constexpr double kIntegralTolerance = 0.005;

pi_gains lambert_w(double zeta, double wn) {
  const auto out = design_lambert_w_pi(kSeed2, zeta, wn);
  EXPECT_TRUE(out.design) << out.failure;
  EXPECT_TRUE(out.design->dominant);
  return out.design->gains;
}

// The Lambert W design, or eq. 14's for the Smith predictor.
pi_gains design(double zeta, double wn, bool smith) {
  if (!smith) return lambert_w(zeta, wn);
  const auto s = design_smith_pi(kSeed2, zeta, wn);
  return s.gains;
}

loop_evaluation evaluate(pi_gains g, bool smith = false) {
  evaluation_options opt;
  opt.smith_predictor = smith;
  return evaluate_pi_loop(kSeed2, g.kp, g.ki, opt);
}

struct table_row {
  double zeta, wn, kp, ki, iae, ise;
};

void check_rows(const std::vector<table_row>& rows, const char* table) {
  for (const auto& r : rows) {
    SCOPED_TRACE(std::string(table) + " zeta " + std::to_string(r.zeta) + " omega_n " + std::to_string(r.wn));
    const auto g = lambert_w(r.zeta, r.wn);
    EXPECT_NEAR(g.kp, r.kp, printed_tolerance(4));
    EXPECT_NEAR(g.ki, r.ki, printed_tolerance(4));
    const auto ev = evaluate(g);
    ASSERT_TRUE(ev.stable);
    EXPECT_NEAR(*ev.iae / r.iae, 1.0, kIntegralTolerance);
    if (r.ise > 0.0) {
      EXPECT_NEAR(*ev.ise / r.ise, 1.0, kIntegralTolerance);
    }
  }
}

TEST(Seed2Reproduction, TableIGainsAndIntegrals) {
  // ISE of omega_n = 0.6 is the erratum below (marked 0 here).
  check_rows({{0.7, 0.7, 1.8808, 0.7775, 2.804, 1.797},
              {0.7, 0.6, 1.6964, 0.7046, 2.913, 0.0},
              {0.7, 0.5, 1.4437, 0.5913, 3.091, 1.961},
              {0.7, 0.4, 1.1175, 0.4498, 3.476, 2.206}},
             "Table I");
}

TEST(Seed2Reproduction, TableIIGainsAndIntegralsWithKi0p6463) {
  // zeta = 0.6: K_i = 0.6463 (printed 0.6663 is a typo; the printed IAE/ISE are 0.6463's).
  check_rows({{0.4, 0.5, 1.1361, 0.7738, 4.307, 2.359},
              {0.5, 0.5, 1.2729, 0.7069, 3.717, 2.153},
              {0.6, 0.5, 1.3736, 0.6463, 3.342, 2.032},
              {0.7, 0.5, 1.4437, 0.5913, 3.091, 1.961}},
             "Table II");
}

TEST(Seed2Reproduction, TableIIPrintedKiIsATypo) {
  const auto g = lambert_w(0.6, 0.5);
  EXPECT_GT(std::abs(g.ki - 0.6663), 0.019);  // the printed value is 0.02 off
  // The printed IAE/ISE are those of K_i = 0.6463: with 0.6663 the computed IAE
  // is 1.2 % off the printed 3.342 (0.15 % with 0.6463, TableII test above).
  const auto typo = evaluate({1.3736, 0.6663});
  EXPECT_GT(std::abs(*typo.iae / 3.342 - 1.0), 2 * kIntegralTolerance);
}

TEST(Seed2Reproduction, TableIIseAtOmega0p6BelongsToTheSmithDesign) {
  const auto lw = evaluate(lambert_w(0.7, 0.6));
  EXPECT_NEAR(*lw.ise, 1.85, 0.005);                         // the Lambert W design's ISE
  EXPECT_GT(std::abs(*lw.ise / 1.699 - 1.0), 0.08);          // not the printed 1.699
  const auto s = design_smith_pi(kSeed2, 0.7, 0.6);
  const auto smith = evaluate(s.gains, /*smith=*/true);
  EXPECT_NEAR(*smith.ise / 1.699, 1.0, kIntegralTolerance);  // which is the Smith predictor's
}

struct comparison_row {
  double zeta, wn;
  bool smith;
  double kp, ki, iae, ise;
};

TEST(Seed2Reproduction, TableIIILambertWVersusSmith) {
  for (const auto& r : {comparison_row{0.85, 0.3, false, 0.869, 0.274, 4.0346, 2.6654},
                        comparison_row{0.85, 0.3, true, 1.040, 0.360, 4.0730, 2.6613},
                        comparison_row{0.7, 0.4, false, 1.117, 0.450, 3.4673, 2.2059},
                        comparison_row{0.7, 0.4, true, 1.240, 0.640, 3.4568, 2.2417}}) {
    SCOPED_TRACE(std::to_string(r.zeta) + (r.smith ? " Smith" : " Lambert W"));
    const auto g = design(r.zeta, r.wn, r.smith);
    EXPECT_NEAR(g.kp, r.kp, printed_tolerance(3));
    EXPECT_NEAR(g.ki, r.ki, printed_tolerance(3));
    const auto ev = evaluate(g, r.smith);
    EXPECT_NEAR(*ev.iae / r.iae, 1.0, kIntegralTolerance);
    EXPECT_NEAR(*ev.ise / r.ise, 1.0, kIntegralTolerance);
  }
}

TEST(Seed2Reproduction, TableIVTransientsToPrintedDigits) {
  struct row {
    double zeta, wn;
    bool smith;
    double ts, tr, mp;
    int ts_decimals, tr_decimals, mp_decimals;
  };
  for (const auto& r : {row{0.85, 0.3, false, 15.6, 5.59, 2.34, 1, 2, 2}, row{0.85, 0.3, true, 9.60, 5.97, 1.80, 2, 2, 2},
                        row{0.7, 0.4, false, 13.9, 3.21, 10.9, 1, 2, 1}, row{0.7, 0.4, true, 14.1, 3.71, 7.82, 1, 2, 2}}) {
    SCOPED_TRACE(std::to_string(r.zeta) + (r.smith ? " Smith" : " Lambert W"));
    const auto g = design(r.zeta, r.wn, r.smith);
    const auto ev = evaluate(g, r.smith);
    EXPECT_NEAR(*ev.settling_time_s, r.ts, printed_tolerance(r.ts_decimals));
    EXPECT_NEAR(*ev.rise_time_s, r.tr, printed_tolerance(r.tr_decimals));
    EXPECT_NEAR(*ev.overshoot_pct, r.mp, printed_tolerance(r.mp_decimals));
  }
}

}  // namespace
}  // namespace relayrig::tuner
