// Seed 2's Smith predictor in the loop (issue 8, item 8), as a user runs it:
// `rig tune --request F --spawn-local` as its own process starts plantsim and
// the emulated controller as two more, identifies a current loop of the PMSM,
// fits the first-order-plus-dead-time model to the points, designs the PI of
// seed 2 eq. 14 on it, and steps it on the rig with the firmware's predictor
// on that model (ctrl_command_t.smith_model_*). `--in-process` runs the same
// request without the bus and gives the same design and step.
#include <unistd.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "support/child_process.hpp"
#include "support/request_file.hpp"

namespace relayrig {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;

using testing::write_request;

json run_tune(const std::string& request_path, const char* where, std::chrono::seconds timeout) {
  std::vector<std::string> argv{RELAYRIG_RIG, "tune", "--request", request_path, where, "--log-level", "warn"};
  if (std::string(where) == "--spawn-local") {
    argv.push_back("--lcm-url");
    argv.push_back(testing::test_lcm_url());
  }
  testing::child_process tune(argv);
  const int code = tune.wait(timeout);
  json out = json::parse(tune.output(), nullptr, false);
  EXPECT_EQ(code, 0) << where << ": " << (out.is_discarded() ? tune.output() : out.value("error", ""));
  return out;
}

// The current loop's step of 5 A: the sensors' noise (0.02 A rms a phase, 12-bit
// ADC on 50 A) is about 0.017 A rms on i_d, 0.33 % of the step, and the peak of
// the record is the largest of the ~10 samples about the true peak: it sits about
// 1.5 sigma high, 0.5 points of overshoot. The fitted model's error (its k, p, h
// from noisy relay points) moves the truth's overshoot from the model's by what
// "predicted" (the truth) shows beside "model_predicted". kOvershootTolerancePct
// is the two together with a margin: 3 sigma of the noise (1 point) plus 0.5 for
// the model.
constexpr double kStepA = 5.0;
constexpr double kOvershootTolerancePct = 1.5;

const json kRequest = json::parse(R"({"loop": "current_d", "preset": "ema-pmsm-10pp",
  "delays_samples": [1, 3, 5], "phase_margins_deg": [60], "relay_amplitude": 10, "step_amplitude": 5,
  "smith": [{"zeta": 0.7, "omega_n_dead_time": 0.3}], "lambert_w": [{"zeta": 0.7, "omega_n_dead_time": 0.2}]})");

void expect_smith_design(const json& out, const char* where) {
  ASSERT_FALSE(out.is_discarded()) << where << ": rig tune printed no JSON";
  ASSERT_EQ(out["status"], "finished") << where << ": " << out["error"];
  const json& stage = out["stages"][0];
  EXPECT_EQ(stage["de_energised"]["inverter_off"], true) << where;
  ASSERT_EQ(stage["pole_placement"].size(), 2u) << where;
  // Beside the Lambert-W design, in the same array.
  EXPECT_EQ(stage["pole_placement"][0]["method"], "lambert_w") << where;
  const json& s = stage["pole_placement"][1];
  ASSERT_EQ(s["method"], "smith") << where << ": " << s.dump();
  ASSERT_FALSE(s.contains("failure")) << where << ": " << s["failure"];
  // The model in the command is the fitted one; its sampled dead time h - T_s/2
  // is the converter's one period (1/(L s + R) at standstill, delayed one PWM period).
  const json& m = s["smith_model"];
  EXPECT_EQ(m["k"], stage["model"]["k"]) << where;
  EXPECT_EQ(m["dead_time_s"], stage["model"]["dead_time_s"]) << where;
  EXPECT_NEAR(m["sampled_delay_samples"].get<double>(), 1.0, 0.1) << where << ": " << m.dump();
  // Seed 2 eq. 14 on the fitted model: K_p = (2 zeta omega_n - p)/k, K_i = omega_n^2/k.
  const double k = m["k"], p = m["p_rad_s"], wn = s["omega_n_rad_s"];
  EXPECT_NEAR(wn, 0.3 / m["dead_time_s"].get<double>(), 1e-9 * wn);
  EXPECT_NEAR(s["kp"].get<double>(), (2.0 * 0.7 * wn - p) / k, 1e-9 * s["kp"].get<double>());
  EXPECT_NEAR(s["ki"].get<double>(), wn * wn / k, 1e-9 * s["ki"].get<double>());
  // Predicted on the model, on the truth, and measured on the rig with the predictor on.
  ASSERT_EQ(s["model_predicted"]["stable"], true) << where;
  ASSERT_EQ(s["predicted"]["stable"], true) << where;
  ASSERT_TRUE(s["validation"].is_object()) << where << ": " << s.dump();
  EXPECT_EQ(s["validation"]["step_amplitude"], kStepA);
  const double model = s["model_predicted"]["overshoot_pct"], truth = s["predicted"]["overshoot_pct"];
  const double measured = s["validation"]["overshoot_pct"];
  EXPECT_NEAR(measured, model, kOvershootTolerancePct) << where << ": " << s.dump();
  EXPECT_NEAR(truth, model, 0.5) << where << ": the fitted model's error, " << s.dump();
  EXPECT_GT(model, 2.0) << "a step without overshoot would test little";
  // The rise time too: 10-90 % interpolated between samples, on a loop that rises in a few tens of them.
  const double rise_model = s["model_predicted"]["rise_time_s"], rise = s["validation"]["rise_time_s"];
  EXPECT_NEAR(rise, rise_model, 0.1 * rise_model) << where;
  std::printf("%s: smith K_p %.4g K_i %.4g, overshoot model %.3f %%, truth %.3f %%, rig %.3f %%; rise %.4g / %.4g ms\n",
              where, s["kp"].get<double>(), s["ki"].get<double>(), model, truth, measured, rise_model * 1e3, rise * 1e3);
}

TEST(SmithOverBus, AFittedSmithPredictorSteppedOnThePmsmCurrentLoopOvershootsAsPredictedAndInProcessTheSame) {
  const std::string request = write_request("smith", kRequest);
  const json bus = run_tune(request, "--spawn-local", 150s);
  expect_smith_design(bus, "--spawn-local");
  const json local = run_tune(request, "--in-process", 120s);
  expect_smith_design(local, "--in-process");
  if (bus.is_discarded() || local.is_discarded() || HasFatalFailure()) return;
  // The same design from the same relay tests (their noise drawn from other
  // places of the stream): the fitted model's k and h agree within a percent,
  // and so the gains; the measured overshoot within the noise of both records.
  const json& a = bus["stages"][0]["pole_placement"][1];
  const json& b = local["stages"][0]["pole_placement"][1];
  for (const char* g : {"kp", "ki"}) EXPECT_NEAR(a[g].get<double>() / b[g].get<double>(), 1.0, 0.02) << g;
  EXPECT_NEAR(a["validation"]["overshoot_pct"].get<double>(), b["validation"]["overshoot_pct"].get<double>(),
              2.0 * kOvershootTolerancePct);
}

// Seed 1's first-order plant 500/(s + 250) has no dead time: its fitted h is the
// hold's T_s/2 (to 0.0025 samples), and the Smith entry says why there is no
// design; the campaign itself finishes.
TEST(SmithOverBus, APlantWithoutDeadTimeGetsNoSmithDesignAndTheReason) {
  const std::string request = write_request("smith-seed1", json::parse(R"({"loop": "scalar",
    "preset": "seed1-first-order", "delays_samples": [1, 3, 5], "phase_margins_deg": [60], "relay_amplitude": 5,
    "smith": [{"zeta": 0.7, "omega_n_rad_s": 2500}]})"));
  const json out = run_tune(request, "--in-process", 60s);
  ASSERT_FALSE(out.is_discarded());
  ASSERT_EQ(out["status"], "finished") << out["error"];
  const json& s = out["stages"][0]["pole_placement"][0];
  EXPECT_EQ(s["method"], "smith");
  ASSERT_TRUE(s.contains("failure")) << s.dump();
  EXPECT_EQ(s["failure"].get<std::string>().rfind("the fitted model has no dead time beyond the hold's T_s/2", 0), 0u)
      << s["failure"];
  EXPECT_FALSE(s.contains("validation"));
}

}  // namespace
}  // namespace relayrig
