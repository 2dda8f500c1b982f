#pragma once
// A tuning campaign over the bus (seed 1 section 3.2, steps 1-5, on the rig):
// for each inserted delay, a relay test on the controller under test, its full-
// rate record analysed by the tuner library, one PI design per phase margin,
// and a step test of each design on the rig. Only messages cross to the plant and
// the controller; the plant's ground truth is used to score, never to tune.
#include <nlohmann/json.hpp>

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "store/run_store.hpp"
#include "tuner/model_fit.hpp"
#include "tuner/plant.hpp"

namespace relayrig::rig {

class in_process_rigs;

// Where a campaign finds its rigs: on the bus at an LCM URL (plantsim and the
// controller under test are other processes, here or on a bench), or simulated
// in this process (rig/in_process_rig.hpp: `rig tune --in-process`).
struct rig_endpoint {
  rig_endpoint(std::string url) : lcm_url(std::move(url)) {}  // NOLINT: a URL is an endpoint
  rig_endpoint(const char* url) : lcm_url(url) {}             // NOLINT
  explicit rig_endpoint(std::shared_ptr<in_process_rigs> rigs) : in_process(std::move(rigs)) {}
  std::string lcm_url;
  std::shared_ptr<in_process_rigs> in_process;  // set: the rigs are these, not the bus's
};

// Seed 2 in the loop: one PI on the first-order-plus-dead-time model fitted
// to the campaign's identified points, for the poles -zeta omega_n +- j omega_n
// sqrt(1 - zeta^2): by dominant pole placement with the matrix Lambert W (seed 2
// eqs. 7-13, campaign_request::lambert_w), or for the delay-free loop of a
// Smith predictor (seed 2 eq. 14, campaign_request::smith). omega_n is given in
// rad/s, or relative to the fitted dead time h as omega_n h (the plant's own
// scale, unknown before the relay tests).
struct pole_placement_spec {
  double zeta = 0.7;
  std::optional<double> omega_n_rad_s;
  std::optional<double> omega_n_dead_time;  // omega_n h [1]
  nlohmann::json to_json() const;
};

struct campaign_request {
  std::string rig_id;
  std::string loop = "scalar";                    // scalar | current_d | current_q | speed
  std::vector<int> delays_samples{1, 3, 5, 7, 9};  // inserted delay tau = M T_s, whole samples
  std::vector<double> phase_margins_deg{60.0};    // each in (0, 90)
  double relay_amplitude = 5.0;                   // U > 0, plant-input unit (V, or A for the speed loop)
  double relay_bias = 0.0;
  // Relay auto-ranging: with a target, relay_amplitude is where short relay
  // tests at the longest delay start; each raises U in proportion (at most 4x a
  // test, within the loop's relay limit) until the oscillation of the loop
  // output reaches the target [loop output unit: A, or rad/s for the speed
  // loop], and the grid runs at that U. Unset: the grid runs at relay_amplitude.
  std::optional<double> relay_target_amplitude;
  std::optional<double> filter_tc_s;              // T_f; default T_s/0.3 (seed 1 eq. 19 as its tables use it)
  std::string estimator = "fourier";              // "fourier" (exact for a sampled linear plant) or "df" (eq. 13)
  int record_samples = 3000;                      // relay-test record length [samples]
  double current_limit_a = 20.0;
  double voltage_limit_v = 200.0;
  bool validate = true;                           // step-test every design on the rig
  // Reference step of the validation [loop output unit]. The speed loop's step
  // is at most what keeps the PI's proportional kick K_p dw within half the
  // relay amplitude (kSpeedStepKickShare), out of current saturation; without
  // the field, the speed loop's step is that bound.
  double step_amplitude = 1.0;
  int validation_samples = 1500;
  double experiment_timeout_s = 30.0;             // per experiment, wall clock
  // Speed loop only: the current loop's gains, closed during the speed loop's
  // relay test (seed 1 section 3.2: current loop first, then speed).
  double inner_kp = 0.0;
  double inner_ki = 0.0;
  // Speed loop only: the operating speed w_0 > 0 the relay test and the
  // validation steps run about [rad/s] (dry friction and the resolver's
  // quantisation make a relay about standstill meaningless).
  double speed_rad_s = 0.0;
  // Speed loop only: clutch the DC load machine to the shaft for the stage (seed 1
  // Fig. 17: the load adds its inertia and the braking k_e k_t / (R_a + R_load)).
  bool load_connected = false;
  // Seed 2's designs on the fitted model, each validated by the same step on
  // the rig as the phase-margin designs ("lambert_w": [{"zeta", "omega_n_rad_s"
  // | "omega_n_dead_time"}, ...]); none by default.
  std::vector<pole_placement_spec> lambert_w;
  // Seed 2's Smith predictor ("smith": the same entries): the PI of eq. 14 on
  // the fitted model, stepped on the rig with the predictor on in the firmware
  // (the model in the command: ctrl_command_t.smith_model_*). Not for the
  // speed loop (refused: its plant is an integrator). None by default.
  std::vector<pole_placement_spec> smith;
  // Seed 1 step 5 instead of the grid ("delay_search": {"bandwidth_hz"}; a
  // cascade stage's select rule delay_search sets it): relay tests by bisection
  // over the whole-sample delays in [min, max] of delays_samples for the
  // longest whose design at the one phase margin has a -3 dB bandwidth >= this
  // target on the model fitted to the points identified so far [Hz].
  std::optional<double> delay_search_bandwidth_hz;
  // The plantsim preset the request was written for ("" any): a rig running
  // another preset is refused before anything moves; `rig tune --spawn-local`
  // starts this preset.
  std::string preset;

  // Parses and validates a request (POST /api/campaigns, rig tune --request);
  // throws std::invalid_argument "<field>: <what was expected>, got <value>".
  static campaign_request from_json(const nlohmann::json& j);
  nlohmann::json to_json() const;
};

// The speed loop's validation step dw keeps K_p |dw| <= kSpeedStepKickShare U:
// the relay test applied +-U about i_q0 without saturating, and the PI's first
// response to a step is its proportional kick K_p dw; the other half of U is
// room for the integral's share and the ripple (the predicted peak |i_q* - i_q0|
// is reported beside it).
inline constexpr double kSpeedStepKickShare = 0.5;

// What a campaign reports as it goes (tuning_event_t kinds, docs/lcm-contract.md).
struct campaign_observer {
  std::function<void(const std::string& kind, int point_index, const nlohmann::json& payload)> on_event;
  // (Live scopes come from the bus: the dashboard's listener turns RECORD blocks into scope frames,
  // dashboard/frames.hpp.)
  // Why the stop flag was raised, read once it was: the outcome's error ("emergency
  // stop"); none or "" leaves a stopped campaign without one (a signal).
  std::function<std::string()> stop_reason;
  // A point and its records are committed to the store (after run_store::add_point).
  std::function<void(std::int64_t run_id, int point_index)> point_committed;
};

// One reachable design of a campaign, typed, for a selection rule (rig/cascade.hpp).
struct campaign_design_summary {
  int point_index = 0;
  int delay_samples = 0;
  double phase_margin_deg = 0.0;
  tuner::pi_gains gains;
  // The step test on the rig (validation), when run.
  std::optional<double> measured_overshoot_pct;
  std::optional<double> measured_rise_time_s;
  // The -3 dB bandwidth of the design on the first-order model fitted to the
  // campaign's identified points (what the tuner knows, not the truth).
  std::optional<double> model_bandwidth_rad_s;
};

// Seed 1 step 5 on the rig (campaign_request::delay_search_bandwidth_hz): the
// relay tests the bisection ran and what it found.
struct delay_search_report {
  double target_bandwidth_rad_s = 0.0;
  double phase_margin_deg = 0.0;
  int min_delay_samples = 0, max_delay_samples = 0;  // the range searched
  struct probe {
    int delay_samples = 0;
    int point_index = 0;  // the point in the campaign (its records' index: the order the tests ran)
    // Of the probe's design on the model fitted to every point of the search;
    // empty: no design or no model (why_none).
    std::optional<double> bandwidth_rad_s;
    // On the model fitted to the points identified when the bisection took its
    // decision at this delay (what the search went by).
    std::optional<double> decided_bandwidth_rad_s;
    std::string why_none;
  };
  std::vector<probe> probes;  // in delay order
  // The final model's bandwidths do not increase with the delay (the bisection's assumption).
  bool monotone = true;
  std::optional<int> delay_samples;  // found: the longest delay meeting the target
  std::string failure_reason;        // none found: why
  int delays_in_range() const { return max_delay_samples - min_delay_samples + 1; }
};

struct campaign_outcome {
  std::string campaign_id;
  std::int64_t run_id = 0;          // in the store, 0 without one
  std::string status;               // "finished", "failed", "stopped", "refused" (did not fit the plant; nothing moved)
  std::string error;                // why it failed or was refused ("<field>: ..." when refused)
  nlohmann::json points = nlohmann::json::array();
  nlohmann::json truth_nyquist;     // [[re, im], ...] or null
  // What the bus lost: {"tests_repeated", "record_gaps", "samples_lost", "blocks_lost"}.
  nlohmann::json losses = nlohmann::json::object();
  // How the campaign left the rig: {"acknowledged", "inverter_off"[, "plant_fault"]}.
  nlohmann::json de_energised = nlohmann::json::object();
  std::vector<campaign_design_summary> designs;  // every reachable design, in the points' order
  std::optional<tuner::model_fit_result> model;  // fitted to the identified points (>= 2 distinct)
  std::vector<tuner::nyquist_point> fourier_points;  // of the usable points, what the model is fitted to
  // Seed 2's designs (campaign_request::lambert_w, then ::smith), in the request's order:
  // [{"method": "lambert_w" | "smith", "zeta", "omega_n_rad_s", "kp", "ki", "dominant" (Lambert W),
  //   "smith_model" (Smith), "model_predicted": {...}, "achieved_phase_margin_deg", "predicted": {...},
  //   "validation": {...}} | {..., "failure"}].
  nlohmann::json pole_placement = nlohmann::json::array();
  // Relay auto-ranging (campaign_request::relay_target_amplitude), null without:
  // {"target_amplitude", "relay_amplitude" (what the grid ran at), "tests": [{"relay_amplitude", "amplitude"}]}.
  nlohmann::json relay_ranging;
  // Seed 1 step 5 (campaign_request::delay_search_bandwidth_hz): the search, instead of a grid.
  std::optional<delay_search_report> delay_search;
  // A resumed run (campaign_resume): the tests analysed from their stored
  // records instead of being run again (relay tests, steps and the ranging).
  int tests_replayed = 0;
};

// What an interrupted campaign kept in the store, to continue it (`rig tune
// --resume RUN`): its run, campaign id, plant, and test records by (index,
// kind). A resumed campaign runs the same request in the same order; each test
// whose record was stored (with what the rig said while it ran: the
// controller's acknowledgement, the plant's ground truth and status) is
// analysed from that record, as rig analyze does from a log, instead of being
// run again; the rest run on the rig. On a noise-free plant the table is then
// the uninterrupted run's, number for number.
struct campaign_resume {
  std::int64_t run_id = 0;
  std::string campaign_id;
  std::string plant;  // as the run's plant reported it
  std::map<std::pair<int, std::string>, nlohmann::json> records;
  // The stored run `run_id` of `store`; throws std::invalid_argument naming
  // --resume when there is none. (A finished run replays whole: a cascade's
  // finished stages.)
  static campaign_resume from_store(const store::run_store& store, std::int64_t run_id);
  const nlohmann::json* record(int index, const std::string& kind) const;
};

// The -3 dB bandwidth of a PI design on a fitted model (the continuous
// equivalent of the sampled loop: its dead time includes the hold's T_s/2).
std::optional<double> model_bandwidth_rad_s(const tuner::first_order_plant& model, const tuner::pi_gains& gains);

// The same campaign with its delays spread over several rigs (`rig tune --rigs
// N`), one campaign per rig run at once, their points merged in the request's
// delay order into the table one rig would give (the model refitted to all
// points). One rig id: run_campaign. Each rig's campaign is its own run in the store.
campaign_outcome run_campaign_on_rigs(const campaign_request& request, const std::vector<std::string>& rig_ids,
                                      const rig_endpoint& at, store::run_store* store,
                                      const campaign_observer& observer, const std::atomic<bool>& stop);

// A new campaign id ("c-" and 10 hex digits of the wall clock in microseconds).
std::string new_campaign_id();

// Runs one campaign; bounded in time by experiment_timeout_s per experiment.
// `store` may be null (nothing kept); an empty campaign_id gets a new one.
// Fail safe (docs/lcm-contract.md, "Lease"): every armed test holds a lease the
// campaign renews; a stop request (polled every 10 ms), a plant fault, a lapsed
// lease or a silent controller or plant ends the experiment at once, and every
// way out sends MODE_DISABLED and waits (bounded) for the controller's
// acknowledgement and the plant's inverter off.
campaign_outcome run_campaign(const campaign_request& request, const rig_endpoint& at, store::run_store* store,
                              const campaign_observer& observer, const std::atomic<bool>& stop,
                              const std::string& campaign_id = {}, const campaign_resume* resume = nullptr);

}  // namespace relayrig::rig
