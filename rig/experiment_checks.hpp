#pragma once
// What must hold before and after an experiment for its Nyquist point to
// describe the plant (issue 9, "fail safe"):
//  - before: the request fits the plant on the bus (a single-channel loop on a
//    single-channel plant, a relay inside the inverter's linear range), so that
//    nothing moves for a request that cannot work;
//  - after: the relay did not saturate in practice (the applied input is the
//    commanded one, the output is near-sinusoidal and the oscillation
//    symmetric), so that no design is made from a point of a clipped loop.
// Pure functions over the request, the plant's description and the record.
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "rig/campaign.hpp"
#include "tuner/relay_analysis.hpp"

namespace relayrig::rig {

// The plant as the bus describes it: ground_truth_t where the plant sends one
// (plantsim), otherwise what the controller's heartbeat says it steps.
struct plant_facts {
  std::string rig_id;
  std::string preset;     // "" unknown
  std::string machine;    // ground_truth_t.machine: "pmsm", "pmfsm", "first-order"; "" unknown
  std::string sensors;    // "phase" or "scalar" (the controller's heartbeat state); "" unknown
  double dc_link_v = 0.0; // [V] nominal DC link; 0 unknown
  bool drive() const { return machine == "pmsm" || machine == "pmfsm" || sensors == "phase"; }
  bool single_channel() const { return machine == "first-order" || sensors == "scalar"; }
};

// "phase" / "scalar" from the controller's heartbeat state ("stepping phase; ...",
// firmware/service.cpp), "" otherwise.
std::string sensors_of_controller_state(const std::string& heartbeat_state);

// The largest relay output (amplitude plus |bias|) the rig can apply linearly on
// the request's loop [plant-input unit]: the command's own limit, and for the
// current loops the inverter's linear range V_dc/sqrt 3 (space-vector
// modulation; the controller's min-max zero sequence) when V_dc is known.
double relay_output_limit(const campaign_request& request, const plant_facts& plant);

// Why the request cannot work on this plant, as "<field>: <what was expected>,
// got <value>"; empty if it can (or if the facts are unknown).
std::string refusal_on_plant(const campaign_request& request, const plant_facts& plant);

// A relay that saturated in practice (seed 1's describing function and the
// Fourier estimate both assume the loop stays linear).
struct saturation_check {
  double max_clamp_rel = 0.0;                 // max |commanded - applied| / U over the clean cycles
  double output_first_harmonic_share = 0.0;   // of the plant output's AC power (1 = sinusoid)
  double half_period_asymmetry = 0.0;         // |T_high - T_low| / T of the relay output
  double output_offset_rel = 0.0;             // |(max + min)/2| / ((max - min)/2) of the plant output
  std::vector<std::string> findings;          // why it is not usable; empty: usable
  bool saturated() const { return !findings.empty(); }
  nlohmann::json to_json() const;
};

// Thresholds: an unsaturated relay test of a linear plant applies exactly what
// it commands (the record's loop_input is relay_output to rounding); its
// output's first-harmonic share is near a triangle wave's 96/pi^4 = 0.986
// (measured 0.980-0.985 on seed 1's plant and the PMSM's current loops, delays
// 1-9), while an output clipped to a fifth of its peak, nearly a square wave
// (8/pi^2 = 0.81), gives 0.90; without a bias both half periods and both output
// peaks are equal to within a sample (measured: 0.000 and <= 0.001).
inline constexpr double kMaxClampRel = 1e-3;
inline constexpr double kMinOutputFirstHarmonicShare = 0.95;
inline constexpr double kMaxHalfPeriodAsymmetry = 0.1;
inline constexpr double kMaxOutputOffsetRel = 0.1;

// `relay_bias` != 0 makes the oscillation asymmetric on purpose: the symmetry
// checks are then skipped.
saturation_check check_relay_saturation(const tuner::relay_record& record, const tuner::relay_analysis& analysis,
                                        double relay_bias);

}  // namespace relayrig::rig
