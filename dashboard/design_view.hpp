#pragma once
// What the dashboard shows of a run's designs beyond the store's JSON: the
// first-order model the run's campaign fitted (rig/stored_run.hpp), with R and L
// for a current loop; the design a selection rule recommends; and, for any one
// design, its Bode and step on that model (what the tuner knows), the ground
// truth's curves where the store kept them, and the step measured on the rig.
// The shapes are docs/web.md's rest/run (`model`, `recommendation`) and
// rest/design tables.
#include <nlohmann/json.hpp>

#include <optional>

#include "rig/cascade.hpp"
#include "store/run_store.hpp"
#include "web/server.hpp"

namespace relayrig::dashboard {

// frames::run_reply of the store's run_details, with the run's `model` and the
// `recommendation` (rig::choose_design by `rule`: the run's own,
// rig::stored_run_rule; its cascade stage's select where it is a stage) added:
// GET /api/runs/<id>.
nlohmann::json run_view(nlohmann::json store_details, const rig::selection_rule& rule = {});

// The store's record index of the step test of design `design` of the point whose
// `index` is `point` (rig/campaign.cpp numbers them point * 100 + the design's
// place among the point's reachable designs); empty when it was not validated.
std::optional<int> validation_record_index(const nlohmann::json& store_details, int point, int design);

// One design of a run: GET /api/runs/<id>/designs/<point>/<design>. `measured`
// is its step record (run_store::record(.., "step")) if any. Throws
// std::out_of_range naming "point" or "design" for a design the run does not
// have, std::invalid_argument for one without gains (its status says why).
nlohmann::json design_view(const nlohmann::json& store_details, int point, int design,
                           const std::optional<nlohmann::json>& measured);

// GET /api/runs/<id>[/region | /designs/<point>/<design>[/gains?format=json|c-header]]
// over the store: the run (run_view), its stabilising set (region_view.hpp), one design (design_view), or its firmware
// form (gains_export.hpp, as rig export-gains writes it); errors as JSON naming
// the field (400 bad index, 404 no such run, point or design).
web::http_reply run_route(const store::run_store& store, const web::http_request& r);

}  // namespace relayrig::dashboard
