#pragma once
// The one place where a campaign's typed results become JSON: the events on the
// bus (tuning_event_t payloads), the points the store keeps and `rig tune`
// prints, and the dashboard's tables and plots read (docs/web.md, "Points").
#include <nlohmann/json.hpp>

#include <string_view>

#include "rig/campaign_results.hpp"
#include "rig/cascade.hpp"

namespace relayrig::rig {

// A point as identified (event point_identified): the delay, the estimates, the
// truth, quality and saturation, the speed loop's operating point.
nlohmann::json point_json(const bus_relay_point& p);

// A design row (events gains_designed and validation_result): the gains, the
// achieved margin and bandwidth and the predicted step on the true loop, and the
// rig's step test when there was one; an unreachable margin says why.
nlohmann::json design_json(const bus_design& d, const bus_relay_point& p);

// Seed 2's design (event pole_placement_design, the stage's "pole_placement"):
// the spec, the fitted model's prediction, and the design row of design_json,
// or the failure.
nlohmann::json pole_placement_json(const pole_placement_result& r, const bus_relay_point* at);

// Relay auto-ranging's result (the stage's "relay_ranging").
nlohmann::json relay_ranging_json(const relay_ranging_result& r);

// Seed 1 step 5's search (the stage's "delay_search"): the range, the probes
// in delay order with their designs' bandwidths on the final model (and on the
// model the bisection decided by), whether they are monotone, what was found or why not.
nlohmann::json delay_search_json(const delay_search_report& r);

// A point when done: point_json, its design rows, the first design's figures at
// the top level (the dashboard's table) and the first scored design's Bode and
// step curves (the dashboard's plots).
nlohmann::json finished_point_json(const bus_campaign_point& pt);

// [[re, im], ...] of the true loop's response, 201 points log-spaced over
// [omega_min / 20, min(5 omega_max, 0.99 pi / T_s)] (the Nyquist plot's truth).
// The Bode curves of a loop evaluated with curves (tuner::evaluate_pi_loop):
// {"freq_hz", "mag_db", "phase_deg" (unwrapped), "of"}; the dashboard's design view uses it too.
nlohmann::json bode_json(const tuner::loop_evaluation& ev, std::string_view of = "open loop C P, ground truth");

nlohmann::json truth_curve_json(const tuner::true_loop& truth, double omega_min_rad_s, double omega_max_rad_s);

// What `rig tune` prints for a single-loop campaign (docs/cascade.md, "Output"):
// the outcome's fields with its points at the top level, as before the
// cascade, and the shape every request prints: "stages" (one), "chosen" (by
// `rule`, empty with "not_chosen" saying why) and "wall_time_s".
nlohmann::json campaign_output_json(const campaign_request& request, const campaign_outcome& out,
                                    const selection_rule& rule, double wall_time_s);

// A preparation step's outcome (rig/preparation.hpp): {"status", "error", "de_energised",
// "current_offsets"?: {"samples", "offset_a", "record_mean_a", "truth_a"}, "resolver_alignment"?:
// {"current_a", "duration_s", "offset_rad", "record_estimate_rad", "settled_spread_rad", "truth_rad", "error_rad"}}.
nlohmann::json preparation_json(const preparation_outcome& p);

// What `rig tune` prints for a cascade: every stage with its campaign's outcome
// and chosen design, "chosen" per loop, "wall_time_s".
nlohmann::json cascade_output_json(const cascade_request& request, const cascade_outcome& out);

}  // namespace relayrig::rig
