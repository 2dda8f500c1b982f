#pragma once
// A run as the store keeps it (store::run_store::run_details: the run's row, its
// request, every finished point with its design rows) read back into the typed
// designs the cascade's selection rules take (rig/cascade.hpp), so that `rig
// export-gains` chooses a stored run's design by the very rule, and on the very
// figures, that a live campaign's choose_design uses: the gains, the step
// measured on the rig, and the -3 dB bandwidth on the first-order model fitted to
// the run's identified points (never the ground truth).
#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

#include "rig/campaign.hpp"
#include "tuner/model_fit.hpp"

namespace relayrig::rig {

// A stored design row with the point it was designed on.
struct stored_design {
  campaign_design_summary summary;  // what choose_design takes
  nlohmann::json point;             // the stored point (point_json's fields and its "designs")
  nlohmann::json row;               // its design row (design_json's fields)
};

// The stored points that were usable (status "identified": finished_point_json
// marks only those), as Nyquist points of their Fourier estimates: what
// run_campaign fits its model to.
std::vector<tuner::nyquist_point> stored_fourier_points(const nlohmann::json& run_details);

// The model run_campaign fitted (tuner::fit_campaign_model on the same points,
// which the store keeps to the last bit: nlohmann's numbers round-trip); empty
// with fewer than 2 usable points at distinct frequencies. A run of `rig tune
// --rigs N` is one run per rig: each is refitted to its own points, as its
// campaign was.
std::optional<tuner::model_fit_result> stored_run_model(const nlohmann::json& run_details);

// Every reachable design of a stored run, in the points' order, as
// run_campaign's design summaries are made live. Throws std::invalid_argument
// naming the stored field ("points[1].designs[0].kp: ...") for a row that is not
// what the store writes.
std::vector<stored_design> stored_designs(const nlohmann::json& run_details);

// The summaries alone, for choose_design.
std::vector<campaign_design_summary> summaries_of(const std::vector<stored_design>& designs);

}  // namespace relayrig::rig
