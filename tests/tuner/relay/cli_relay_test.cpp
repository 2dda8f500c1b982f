// The relay subcommands beyond the contract's two: analyze (round trip through
// relay-sim --record, NaN, too few cycles), grid, target and fit, run as the
// built executable.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdio>
#include <fstream>
#include <string>

#include "cli_runner.hpp"

namespace relayrig::tuner {
namespace {

const std::string seed_loop = "--ts 80e-6 --relay 5 --filter-tc 2.6666666666666667e-4 ";
const std::string seed_plant = "--k 500 --p 250 ";

std::string temp_csv(const std::string& name) { return "/tmp/relayrig_tuner_relay_" + name + ".csv"; }

// A JSON number after "key": in the CLI's pretty-printed output.
double json_number(const std::string& out, const std::string& key) {
  const auto at = out.find("\"" + key + "\": ");
  if (at == std::string::npos) return std::nan("");
  return std::stod(out.substr(at + key.size() + 4));
}

TEST(AnalyzeCli, RecordedRelaySimGivesTheSameGains) {
  const std::string csv = temp_csv("roundtrip");
  const auto sim = test::run_tuner("relay-sim " + seed_plant + seed_loop +
                                   "--delay-samples 5 --phase-margin 60 --record " + csv);
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  const auto an = test::run_tuner("analyze --csv " + csv +
                                  " --ts 80e-6 --delay-samples 5 --filter-tc 2.6666666666666667e-4 --phase-margin 60");
  ASSERT_EQ(an.exit_code, 0) << an.err;
  // The record stops where the simulator settled (1e-9), and the analyzer uses
  // its later settled cycles, still carrying ~1e-8 of transient: 1e-6 is ample.
  EXPECT_NEAR(json_number(an.out, "kp") / json_number(sim.out, "kp"), 1.0, 1e-6);
  EXPECT_NEAR(json_number(an.out, "ti") / json_number(sim.out, "ti"), 1.0, 1e-6);
  EXPECT_EQ(json_number(an.out, "period_samples"), 32.0);
  std::remove(csv.c_str());
}

TEST(AnalyzeCli, NaNInTheRecordingExitsTwo) {
  const std::string csv = temp_csv("nan");
  {
    std::ofstream f(csv);
    f << "step,relay_output,relay_input,loop_input,loop_output\n";
    for (int n = 0; n < 200; ++n)
      f << n << "," << ((n / 10) % 2 ? -1 : 1) << "," << (n == 77 ? "nan" : "0.5") << ",1,0.25\n";
  }
  const auto r = test::run_tuner("analyze --csv " + csv + " --ts 1e-4");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("relay_input[77]"), std::string::npos) << r.err;
  std::remove(csv.c_str());
}

TEST(AnalyzeCli, TooFewCyclesExitThree) {
  const std::string csv = temp_csv("short");
  {
    std::ofstream f(csv);
    f << "relay_output,relay_input,loop_output\n";
    for (int n = 0; n < 45; ++n) f << ((n / 10) % 2 ? -1 : 1) << ",0.5,0.25\n";
  }
  const auto r = test::run_tuner("analyze --csv " + csv + " --ts 1e-4");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.err.rfind("error: cycles: expected at least 3", 0), 0u) << r.err;
  std::remove(csv.c_str());
}

TEST(GridCli, OneRowPerDelayAndMarginWithUnreachableMarked) {
  const auto r = test::run_tuner("grid " + seed_plant + seed_loop + "--delays 1,5 --phase-margins 60,85");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::size_t rows = 0;
  for (auto at = r.out.find("\"reachable\""); at != std::string::npos; at = r.out.find("\"reachable\"", at + 1)) ++rows;
  EXPECT_EQ(rows, 4u);
  EXPECT_NE(r.out.find("\"reachable\": false"), std::string::npos);  // 85 deg at M = 1
  EXPECT_NE(r.out.find("\"model\": {"), std::string::npos);
}

TEST(TargetCli, UnreachableBandwidthExitsThree) {
  const auto ok = test::run_tuner("target " + seed_plant + seed_loop + "--phase-margin 45 --bandwidth 3000");
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_GE(json_number(ok.out, "bandwidth"), 3000.0);
  const auto no = test::run_tuner("target " + seed_plant + seed_loop + "--phase-margin 45 --bandwidth 1e6");
  EXPECT_EQ(no.exit_code, 3);
  EXPECT_EQ(no.err.rfind("error: --bandwidth:", 0), 0u) << no.err;
}

TEST(FitCli, PointsGiveTheModelAndTooFewPointsAreBadInput) {
  // Three exact points of 2/(s + 1) e^{-0.1 s} at w = 1, 2, 4.
  std::string pts;
  for (double w : {1.0, 2.0, 4.0}) {
    const std::complex<double> g = 2.0 / std::complex<double>(1.0, w) * std::polar(1.0, -0.1 * w);
    char buf[128];
    std::snprintf(buf, sizeof buf, "%s%.17g,%.17g,%.17g", pts.empty() ? "" : ",", w, std::abs(g), std::arg(g));
    pts += buf;
  }
  const auto r = test::run_tuner("fit --points " + pts);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NEAR(json_number(r.out, "k"), 2.0, 1e-6);
  EXPECT_NEAR(json_number(r.out, "dead_time"), 0.1, 1e-6);
  EXPECT_EQ(test::run_tuner("fit --points 1,2,-1").exit_code, 2);
}

}  // namespace
}  // namespace relayrig::tuner
