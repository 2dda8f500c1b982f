// The CLI contract of lambertw-pi, smith-pi, evaluate, stability-region and
// reproduce seed2-*, run on the built tuner executable.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "../relay/cli_runner.hpp"

namespace relayrig::tuner::test {
namespace {

const std::string kSeed2 = " --km 1 --tm 4 --dead-time 1";

nlohmann::json run_ok(const std::string& args) {
  const auto r = run_tuner(args);
  EXPECT_EQ(r.exit_code, 0) << args << "\n" << r.err;
  return nlohmann::json::parse(r.out);
}

void expect_exit(const std::string& args, int code, const std::string& subject) {
  const auto r = run_tuner(args);
  EXPECT_EQ(r.exit_code, code) << args;
  EXPECT_EQ(r.err.rfind("error: " + subject, 0), 0u) << args << "\n" << r.err;
  EXPECT_TRUE(r.out.empty()) << args;
}

TEST(DesignCli, LambertWPiPrintsGainsAssignedPoleAndSortedRightmostRoots) {
  const auto j = run_ok("lambertw-pi" + kSeed2 + " --zeta 0.7 --wn 0.5");
  EXPECT_NEAR(j["kp"].get<double>(), 1.4437, 5e-5);
  EXPECT_NEAR(j["ki"].get<double>(), 0.5913, 5e-5);
  EXPECT_NEAR(j["assigned"][0].get<double>(), -0.35, 1e-15);
  EXPECT_TRUE(j["dominant"].get<bool>());
  const auto& roots = j["rightmost"];
  ASSERT_GE(roots.size(), 3u);
  for (std::size_t i = 0; i < roots.size(); ++i) {
    EXPECT_GE(roots[i][1].get<double>(), 0.0);
    if (i > 0) {
      EXPECT_GE(roots[i - 1][0].get<double>(), roots[i][0].get<double>());
    }
  }
  EXPECT_TRUE(j["stabilising_set"]["inside"].get<bool>());
  EXPECT_TRUE(j["warnings"].empty());
}

TEST(DesignCli, LambertWPiReportsANonDominantDesign) {
  const auto j = run_ok("lambertw-pi" + kSeed2 + " --zeta 0.3 --wn 2");
  EXPECT_FALSE(j["dominant"].get<bool>());
  EXPECT_GT(j["rightmost"][0][0].get<double>(), 0.0);  // a real root in the right half plane
  EXPECT_EQ(j["warnings"].size(), 2u);                  // not dominant, and outside the stabilising set
  EXPECT_FALSE(j["stabilising_set"]["inside"].get<bool>());
}

TEST(DesignCli, BadInputExitsTwoNamingTheFlag) {
  expect_exit("lambertw-pi --km 1 --tm 4 --zeta 0.7 --wn 0.5", 2, "--dead-time");     // dead time required
  expect_exit("smith-pi" + kSeed2 + " --zeta 0.7", 2, "--wn");                         // missing
  expect_exit("smith-pi" + kSeed2 + " --zeta 0.7 --wn fast", 2, "--wn");               // not a number
  expect_exit("lambertw-pi" + kSeed2 + " --zeta 0 --wn 0.5", 2, "--zeta");             // not > 0
  expect_exit("lambertw-pi" + kSeed2 + " --zeta 0.7 --wn -1", 2, "--wn");
  expect_exit("smith-pi --k 1 --p 1 --km 1 --tm 4 --zeta 0.7 --wn 0.5", 2, "--k/--p and --km/--tm");
  expect_exit("evaluate" + kSeed2 + " --kp 1", 2, "--ki");
  expect_exit("evaluate" + kSeed2 + " --kp 1 --ki 0.3 --ts 0", 2, "--ts");
  expect_exit("evaluate" + kSeed2 + " --kp 1 --ki 0.3 --horizon -5", 2, "--horizon");
  expect_exit("stability-region --km 1 --tm 4", 2, "--dead-time");
  expect_exit("stability-region --km -1 --tm 4 --dead-time 1", 2, "--km");
  expect_exit("reproduce seed2-table9", 2, "table");
}

TEST(DesignCli, PolesTooFastForTheDeadTimeExitThree) {
  // zeta omega_n h = 14: the gains are O(e^{-14}) and eqs. 12-13 cannot be
  // verified in double precision; at omega_n = 1e4 e^{h lambda} overflows.
  expect_exit("lambertw-pi" + kSeed2 + " --zeta 0.7 --wn 20", 3, "lambertw-pi");
  expect_exit("lambertw-pi" + kSeed2 + " --zeta 0.7 --wn 1e4", 3, "lambertw-pi");
}

TEST(DesignCli, SmithPiWarnsAboutNegativeProportionalGain) {
  const auto j = run_ok("smith-pi" + kSeed2 + " --zeta 0.3 --wn 0.3");
  EXPECT_LT(j["kp"].get<double>(), 0.0);
  EXPECT_EQ(j["warnings"].size(), 1u);
  EXPECT_EQ(run_ok("smith-pi" + kSeed2 + " --zeta 0.85 --wn 0.3")["warnings"].size(), 0u);
}

TEST(DesignCli, EvaluateUnstableLoopExitsZeroWithNullStepMetrics) {
  const auto j = run_ok("evaluate" + kSeed2 + " --kp 8 --ki 1");
  EXPECT_FALSE(j["stable"].get<bool>());
  EXPECT_TRUE(j["phase_margin_deg"].is_number());
  for (const char* key : {"overshoot_pct", "rise_time_s", "settling_time_s", "iae", "ise"})
    EXPECT_TRUE(j[key].is_null()) << key;
}

TEST(DesignCli, EvaluateSmithHasNullMarginsAndInfiniteGainMarginIsNull) {
  const auto s = run_ok("evaluate" + kSeed2 + " --kp 1.04 --ki 0.36 --smith");
  EXPECT_TRUE(s["stable"].get<bool>());
  EXPECT_TRUE(s["phase_margin_deg"].is_null());
  EXPECT_TRUE(s["gain_margin_db"].is_null());
  EXPECT_NEAR(s["settling_time_s"].get<double>(), 9.60, 0.005);
  // No dead time, first-order plant: the phase never reaches -180 deg.
  const auto n = run_ok("evaluate --k 500 --p 250 --kp 3 --ki 4000 --horizon 0.05");
  EXPECT_TRUE(n["gain_margin_db"].is_null());
  EXPECT_TRUE(n["phase_margin_deg"].is_number());
}

TEST(DesignCli, EvaluateCurvesGivesPlottableArrays) {
  const auto j = run_ok("evaluate" + kSeed2 + " --kp 0.86903 --ki 0.2741 --curves");
  EXPECT_GT(j["step"]["t_s"].size(), 100u);
  EXPECT_EQ(j["step"]["t_s"].size(), j["step"]["y"].size());
  EXPECT_GT(j["disturbance"]["t_s"].back().get<double>(), 59.0);
  EXPECT_EQ(j["nyquist"]["re"].size(), j["bode"]["magnitude_db"].size());
}

TEST(DesignCli, StabilityRegionBoundaryIncreasesInKp) {
  const auto j = run_ok("stability-region" + kSeed2);
  EXPECT_NEAR(j["kp_min"].get<double>(), -1.0, 1e-12);
  EXPECT_NEAR(j["kp_max"].get<double>(), 6.9345, 1e-4);
  const auto& b = j["boundary"];
  for (std::size_t i = 1; i < b.size(); ++i) EXPECT_GT(b[i][0].get<double>(), b[i - 1][0].get<double>());
}

TEST(DesignCli, ReproduceSeed2TablesHavePaperComputedDiffCells) {
  for (const char* table : {"seed2-table1", "seed2-table2", "seed2-table3", "seed2-table4"}) {
    const auto j = run_ok(std::string("reproduce ") + table);
    ASSERT_TRUE(j["rows"].is_array()) << table;
    EXPECT_EQ(j["rows"].size(), 4u);
    EXPECT_FALSE(j["errata"].empty());
    for (const auto& row : j["rows"])
      for (const auto& c : j["columns"]) {
        const auto& cell = row[c.get<std::string>()];
        if (!cell.is_object()) continue;
        EXPECT_TRUE(cell["paper"].is_number() && cell["computed"].is_number() && cell["diff"].is_number());
      }
  }
}

}  // namespace
}  // namespace relayrig::tuner::test
