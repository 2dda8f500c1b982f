#pragma once
// The PI stabilising set of a run's fitted model, with the run's designs placed
// in it: GET /api/runs/<id>/region (docs/web.md rest/region). The set is the
// D-partition of Silva, Datta and Bhattacharyya ("PI stabilization of
// first-order systems with time delay", tuner/stability_region.hpp) on the
// continuous model k e^{-Ls}/(s + p) the campaign fitted, whose dead time holds
// the hold's T_s/2: what the tuner knows of the sampled loop.
#include <nlohmann/json.hpp>

namespace relayrig::dashboard {

// Of the store's run_details (run_route's). `region` is null, with `reason`
// saying why, for a run without a fitted model or whose model has no dead time
// or a non-positive gain.
nlohmann::json region_view(const nlohmann::json& store_details);

}  // namespace relayrig::dashboard
