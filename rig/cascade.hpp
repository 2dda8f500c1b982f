#pragma once
// The PMSM cascade (seed 1 section 3.2, Figs. 13-17, Table 3): tune the d- and
// q-axis current loops by relay campaigns, choose a design of each by a rule,
// then tune the speed loop with the chosen current gains closed, about an
// operating speed, with the DC load machine clutched in or out (Fig. 17).
// Each stage is an ordinary campaign (rig/campaign.hpp) on the same rig; the
// cascade chooses between the stages, and only from what the rig measured and
// what the tuner identified, never from the plant's ground truth.
#include <nlohmann/json.hpp>

#include <atomic>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "rig/campaign.hpp"
#include "rig/preparation.hpp"
#include "store/run_store.hpp"

namespace relayrig::rig {

// How a stage's design is chosen among its grid's.
struct selection_rule {
  enum class kind {
    // The fastest design (shortest 10-90 % rise time measured on the rig) whose
    // measured overshoot is at most max_overshoot_pct; needs the step validation.
    fastest_within_overshoot,
    // The design whose -3 dB bandwidth on the identified model is nearest the target.
    target_bandwidth,
    // Seed 1 step 5: the stage runs no grid but a search (campaign_request::
    // delay_search_bandwidth_hz): the longest delay whose design, at the stage's one
    // phase margin, has a -3 dB bandwidth on the identified model >= the target.
    delay_search,
  };
  kind rule = kind::fastest_within_overshoot;
  double max_overshoot_pct = 10.0;
  double target_bandwidth_hz = 0.0;

  static const char* name(kind k);
  // Throws std::invalid_argument "<field>.<key>: ..." for a bad rule.
  static selection_rule from_json(const nlohmann::json& j, const std::string& field);
  nlohmann::json to_json() const;
};

// The design a rule chose, and why.
struct chosen_design {
  campaign_design_summary design;
  std::string reason;
  nlohmann::json to_json() const;
};

// The chosen design of a stage's designs, or empty with the reason none qualified.
// The delay_search rule takes the design the campaign's search found (`search`,
// campaign_outcome::delay_search; none: the campaign ran a grid, and none is chosen).
std::optional<chosen_design> choose_design(const std::vector<campaign_design_summary>& designs,
                                           const selection_rule& rule, std::string& why_none,
                                           const delay_search_report* search = nullptr);

// The rule a single-loop request is chosen by: its search's (delay_search) when
// it asks for one, else the default.
selection_rule single_loop_rule(const campaign_request& request);

// The cascade of `store` a campaign id belongs to: "<cascade id>" for its
// stages "<cascade id>-<k>" and preparation steps "<cascade id>-prep<k>" (with
// the cascade's request kept in the store's `cascades`), "" for none.
std::string cascade_of_campaign(const store::run_store& store, const std::string& campaign_id);

// The rule a stored run's design was chosen by: its cascade stage's select
// (the stage k of its campaign id), else its request's (single_loop_rule);
// the default for a run whose request no longer parses.
selection_rule stored_run_rule(const store::run_store& store, const nlohmann::json& run_details);

struct speed_stage {
  campaign_request request;  // its inner gains are the chosen current_q design's
  selection_rule select;
};

struct cascade_request {
  std::string rig_id;
  std::string preset;          // "" any; `rig tune --spawn-local` starts it
  campaign_request current;    // the current stages' campaign (loop set per stage: current_d, then current_q)
  selection_rule current_select;
  // One speed stage, or two: load out and load in (seed 1 Fig. 17), in the request's order.
  std::vector<speed_stage> speed;
  // "prepare": the current-sensor offsets before the current stages, the
  // resolver alignment (with the chosen current gains) before the speed stages.
  preparation_request prepare;

  // {"loop": "cascade", "rig_id", "preset"?, "current": {...}, "speed": {...} or
  // [{...}, {...}], "select"?: {...}, "prepare"?: {...}, common campaign fields}: a stage's object
  // takes any campaign field but rig_id, loop, preset and the inner gains, and
  // its own "select"; the fields beside the stages apply to every stage. Throws
  // std::invalid_argument naming the field ("current.relay_amplitude: ...").
  static cascade_request from_json(const nlohmann::json& j);
  nlohmann::json to_json() const;
  // Every stage's campaign request (the current stages' once), to check against a plant.
  std::vector<const campaign_request*> stage_requests() const;
};

struct cascade_stage {
  std::string loop;  // current_d, current_q, speed
  campaign_request request;
  selection_rule select;
  campaign_outcome outcome;
  std::optional<chosen_design> chosen;
  std::string why_none;  // no design chosen: why
  // Its key in the output's "chosen": the loop; of two speed stages, the one
  // with the load in is "speed_load_connected".
  std::string key(const std::vector<cascade_stage>& stages) const;
};

struct cascade_outcome {
  std::string status;  // "finished", "failed", "stopped", "refused"
  std::string error;
  // The preparation steps run, in order, each on every rig: {rig_id, outcome}.
  std::vector<std::pair<std::string, preparation_outcome>> preparation;
  std::vector<cascade_stage> stages;
  double wall_time_s = 0.0;
};

// Runs the stages in order on the rig; a stage that does not finish, or from
// which no design is chosen, ends the cascade with its reason (every stage
// de-energises the rig on its way out: rig/campaign.hpp).
// `rig_ids`: the rigs each stage's delays are spread over (run_campaign_on_rigs);
// empty: the request's rig. With a `cascade_id`, stage k's campaign is
// "<cascade_id>-<k>" (one rig), so that its events are the cascade's by prefix.
// What an interrupted cascade kept in the store (`rig tune --resume`): the run
// of each stage that began, by stage number k (1-based, campaign
// "<cascade_id>-<k>"). A resumed cascade runs its request again on one rig:
// the preparation steps run again (they calibrate the controller in hand), and
// each stage continues its run (campaign_resume): its stored tests analysed
// from their records, the rest run on the rig.
struct cascade_resume {
  std::map<int, campaign_resume> stages;
};

cascade_outcome run_cascade(const cascade_request& request, const rig_endpoint& at, store::run_store* store,
                            const campaign_observer& observer, const std::atomic<bool>& stop,
                            const std::vector<std::string>& rig_ids = {}, const std::string& cascade_id = {},
                            const cascade_resume* resume = nullptr);

}  // namespace relayrig::rig
