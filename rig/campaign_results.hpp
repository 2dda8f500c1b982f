#pragma once
// What a campaign on the bus finds, typed (the tuner's engine,
// tuner::run_relay_campaign, runs it through rig::run_campaign's bus runner);
// JSON is made of it in one place, rig/campaign_json.cpp.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rig/experiment_checks.hpp"
#include "rig/step_metrics.hpp"
#include "tuner/campaign.hpp"
#include "tuner/relay_analysis.hpp"
#include "tuner/true_loop.hpp"

namespace relayrig::rig {

// The speed loop's operating point of a relay test, from the truth and the record.
struct speed_operating_point {
  double speed_rad_s = 0.0;               // w_0 the relay ran about
  double iq0_a_true = 0.0;                // the current that holds w_0 on the true shaft
  double inertia_kgm2 = 0.0;              // rotor, plus the load machine when clutched
  double b_eq_nms = 0.0;                  // viscous friction plus the load machine's k_e k_t / (R_a + R_load)
  bool load_connected = false;
  std::optional<double> iq0_a_measured;   // the mean of the relay's two levels
};

// One relay test on the rig and what it identified.
struct bus_relay_point {
  int index = 0;                     // in the campaign
  int delay_samples = 0;             // inserted delay M
  double filter_tc_s = 0.0;          // T_f
  double sample_time_s = 0.0;        // of the record (the tested loop's T_s)
  int experiment_retries = 0;        // tests repeated for a record gap
  tuner::nyquist_estimator estimator = tuner::nyquist_estimator::fourier;
  tuner::relay_analysis analysis;
  std::optional<saturation_check> saturation;  // when identified
  // The true loop (ground truth, never used to tune) and its response at omega.
  std::shared_ptr<const tuner::true_loop> truth_loop;
  std::optional<tuner::nyquist_point> truth;
  std::optional<speed_operating_point> operating_point;

  bool identified() const { return analysis.ok(); }
  // The request's estimate of an identified point (saturated or not).
  const std::optional<tuner::nyquist_point>& chosen() const {
    return estimator == tuner::nyquist_estimator::fourier ? analysis.fourier : analysis.describing_function;
  }
  bool usable() const { return identified() && saturation && !saturation->saturated(); }
  // What the engine designs on: the chosen estimate of a usable point.
  std::optional<tuner::nyquist_point> estimate(tuner::nyquist_estimator e) const {
    if (!usable()) return std::nullopt;
    return e == tuner::nyquist_estimator::fourier ? analysis.fourier : analysis.describing_function;
  }
  // "identified", "not identified: ...", "not usable: the relay saturated: ...".
  std::string status() const;
};

// A design's step test on the rig.
struct step_validation {
  step_metrics measured;
  double step_amplitude = 0.0;                          // [loop unit] (the speed loop's about w_0)
  std::optional<double> peak_current_step_a;            // speed loop: max |i_q - i_q(0)| measured
  std::optional<double> predicted_peak_current_step_a;  // the same on the true loop
};

using bus_design = tuner::campaign_design<step_validation>;
using bus_campaign_point = tuner::campaign_point_of<bus_relay_point, step_validation>;

// Seed 2's design for one entry of campaign_request::lambert_w or ::smith.
struct pole_placement_result {
  pole_placement_spec spec;
  std::string method = "lambert_w";     // "lambert_w" | "smith"
  std::optional<double> omega_n_rad_s;  // the natural frequency used (the spec's, or omega_n h / h)
  std::string failure;                  // why there is none ("" : designed)
  // Lambert W: the assigned poles are the rightmost roots (checked independently).
  std::optional<bool> dominant;
  // Smith: the model the firmware's predictor ran (the fitted one) and its sample time.
  std::optional<tuner::first_order_plant> smith_model;
  double sample_time_s = 0.0;
  // The design's loop on the fitted model (Smith: the sampled loop with the
  // predictor, read on the samples; no margins).
  std::optional<tuner::loop_evaluation> model_predicted;
  std::optional<bus_design> design;     // its gains, the truth's score and the rig's step, as a phase-margin design's
  int delay_samples = 0;                // the point whose operating conditions the step ran at
};

// Relay auto-ranging (campaign_request::relay_target_amplitude): the short tests and the U the grid runs at.
struct relay_ranging_result {
  struct test {
    double relay_amplitude = 0.0;
    std::optional<double> amplitude;  // of the relay input over the clean cycles; none: no settled oscillation
    std::string why;                  // why none
  };
  double target_amplitude = 0.0;
  double relay_amplitude = 0.0;  // what the grid runs at
  std::vector<test> tests;
};

}  // namespace relayrig::rig
