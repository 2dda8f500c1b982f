#pragma once
// One design of a stored run in firmware form: the PI form and its Tustin
// discretisation as the firmware runs it (control/pi_controller.hpp), the gains
// with units, T_s, the limits, and where the design came from; as one JSON
// document, and as a C header written from it. `rig export-gains` prints them;
// the dashboard serves them (GET /api/runs/<id>/designs/<point>/<k>/gains).
#include <nlohmann/json.hpp>

#include <string>

#include "dashboard/frames.hpp"
#include "rig/stored_run.hpp"

namespace relayrig::dashboard {

// A design of a run (rig/stored_run.hpp), why it was chosen and by what
// ({"point", "phase_margin_deg"} by hand, a selection rule's JSON, ...).
struct gains_choice {
  rig::stored_design design;
  std::string reason;
  nlohmann::json chosen_by;
};

// `details`: the store's run_details of the run; `u`: the units of its loop.
nlohmann::json gains_json(const gains_choice& c, const nlohmann::json& details, const loop_units& u);
// The C header of gains_json's document: #defines that read back to the stored doubles.
std::string gains_c_header(const nlohmann::json& gains);

}  // namespace relayrig::dashboard
