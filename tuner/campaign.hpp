#pragma once
// Relay tuning campaigns (seed 1 section 3.2, steps 1-5; Tables 1 and 2): one
// relay experiment per inserted delay tau = M T_s, one PI design per phase
// margin on the identified point (eqs. 16-17), each scored on the true loop
// (tuner/true_loop.hpp: "achieved" is the exact sampled loop of the firmware's
// Tustin PI) and, where the runner can, validated by a step on the plant; and a
// first-order model fitted to the identified points (the source of eq. 6's
// predictions and of seed 2's designs).
//
// One engine, run_relay_campaign, behind an experiment-runner seam:
//   simulated_relay_runner  the relay on a known first-order plant (below);
//   rig::bus_relay_runner   the relay test on a rig over the bus (rig/campaign.cpp).
// A runner provides
//   using point = ...;       what one experiment identified: point.estimate(e) is
//                            the Nyquist estimate to design on (empty: none, the
//                            point says why);
//   using validation = ...;  a design's test on the plant (no_validation: none);
//   point identify(int loop_delay_samples);
//   const true_loop* truth(const point&) const;       null: nothing to score on;
//   std::optional<validation> validate(const point&, const campaign_design<validation>&);
//   bool predict_step() const;   score with the unit step (predicted figures) or margins only.
// An observer (campaign_silence: none) hears each point as identified, each
// reachable design as designed and validated, and each point when done.
#include <functional>
#include <numbers>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "tuner/model_fit.hpp"
#include "tuner/nyquist_design.hpp"
#include "tuner/relay_simulation.hpp"
#include "tuner/true_loop.hpp"

namespace relayrig::tuner {

enum class nyquist_estimator { describing_function, fourier };

// The campaign's grid: delays x phase margins.
struct campaign_grid {
  std::vector<int> loop_delays_samples;
  std::vector<double> phase_margins_deg;  // each in (0, 90)
  nyquist_estimator estimator = nyquist_estimator::fourier;
  bool validate = false;  // test every reachable design on the plant (runners that can)
  bool curves = false;    // the first reachable design of each point keeps its Bode and step curves
};

struct no_validation {};

// One design of a campaign.
template <class Validation>
struct campaign_design {
  double phase_margin_deg = 0.0;
  pi_design design;
  std::optional<design_score> scored;               // on the true loop, when known
  std::optional<double> achieved_phase_margin_deg;  // = scored's: of C(z) P(z), the firmware's PI
  std::optional<double> achieved_bandwidth_rad_s;   // -3 dB of the same loop closed
  std::optional<Validation> validation;             // the runner's test of it
};

template <class Point, class Validation>
struct campaign_point_of {
  int loop_delay_samples = 0;
  Point identification;
  std::vector<campaign_design<Validation>> designs;  // one per phase margin, in the grid's order
};

template <class Point, class Validation>
struct campaign_table_of {
  std::vector<campaign_point_of<Point, Validation>> points;
  // Fitted to the identified points' Fourier estimates (at least 2, at distinct frequencies).
  std::optional<model_fit_result> model;
};

// The design for a phase margin on an identified point, scored on the truth
// (null: not scored); the scored step's horizon is 60 periods of the point.
template <class Validation = no_validation>
campaign_design<Validation> design_on_point(const nyquist_point& point, double phase_margin_deg,
                                            const true_loop* truth, bool step, bool curves) {
  campaign_design<Validation> d;
  d.phase_margin_deg = phase_margin_deg;
  d.design = design_pi_from_point(point, phase_margin_deg * std::numbers::pi / 180.0);
  if (d.design.reachable && truth) {
    const double horizon_s = 60.0 * 2.0 * std::numbers::pi / point.omega_rad_s;
    d.scored = truth->score(d.design.gains, horizon_s, step, curves);
    d.achieved_phase_margin_deg = d.scored->achieved_phase_margin_deg();
    d.achieved_bandwidth_rad_s = d.scored->achieved_bandwidth_rad_s();
  }
  return d;
}

// The model fit of a campaign: needs two points at distinct frequencies (equal
// periods give equal points).
std::optional<model_fit_result> fit_campaign_model(const std::vector<nyquist_point>& fourier_points);

struct campaign_silence {
  template <class P> void identified(const P&) {}
  template <class P, class D> void designed(const P&, const D&) {}
  template <class P, class D> void validated(const P&, const D&) {}
  template <class C> void finished(const C&) {}
};

template <class Runner, class Observer = campaign_silence>
campaign_table_of<typename Runner::point, typename Runner::validation> run_relay_campaign(
    Runner& runner, const campaign_grid& grid, Observer&& observer = {}) {
  using validation = typename Runner::validation;
  campaign_table_of<typename Runner::point, validation> table;
  std::vector<nyquist_point> fourier_points;
  for (const int m : grid.loop_delays_samples) {
    campaign_point_of<typename Runner::point, validation> pt{m, runner.identify(m), {}};
    observer.identified(pt.identification);
    if (const auto f = pt.identification.estimate(nyquist_estimator::fourier)) fourier_points.push_back(*f);
    if (const auto est = pt.identification.estimate(grid.estimator)) {
      const true_loop* truth = runner.truth(pt.identification);
      bool curves = grid.curves;
      for (const double pm : grid.phase_margins_deg) {
        auto d = design_on_point<validation>(*est, pm, truth, runner.predict_step(), curves);
        if (d.design.reachable) {
          curves = false;
          observer.designed(pt.identification, d);
          if (grid.validate) {
            d.validation = runner.validate(pt.identification, d);
            if (d.validation) observer.validated(pt.identification, d);
          }
        }
        pt.designs.push_back(std::move(d));
      }
    }
    observer.finished(pt);
    table.points.push_back(std::move(pt));
  }
  table.model = fit_campaign_model(fourier_points);
  return table;
}

// ---- The simulated runner: the relay on a known first-order plant ----------

// One relay experiment and what it identifies.
struct relay_identification {
  relay_experiment_config config;
  relay_simulation_result experiment;
  nyquist_point describing_function;  // seed 1 eq. 13 from the period and relay-input peak
  nyquist_point fourier;              // first-harmonic estimate
  nyquist_point truth;                // the true sampled loop's response at omega
  const nyquist_point& point(nyquist_estimator e) const {
    return e == nyquist_estimator::fourier ? fourier : describing_function;
  }
  std::optional<nyquist_point> estimate(nyquist_estimator e) const {
    return experiment.settled ? std::optional<nyquist_point>(point(e)) : std::nullopt;
  }
};

// Runs the experiment; experiment.settled is false (with a reason) if it did not settle.
relay_identification identify_by_relay(const first_order_plant& plant, const relay_experiment_config& config,
                                       const relay_settle_rule& rule = {});

class simulated_relay_runner {
 public:
  using point = relay_identification;
  using validation = no_validation;
  simulated_relay_runner(const first_order_plant& plant, const relay_experiment_config& base,
                         const relay_settle_rule& rule = {})
      : plant_(plant), base_(base), rule_(rule), truth_(plant, base.sample_time_s) {}
  point identify(int loop_delay_samples) const;
  const true_loop* truth(const point&) const { return &truth_; }
  std::optional<no_validation> validate(const point&, const campaign_design<no_validation>&) const {
    return std::nullopt;
  }
  bool predict_step() const { return false; }

 private:
  first_order_plant plant_;
  relay_experiment_config base_;
  relay_settle_rule rule_;
  sampled_plant_loop truth_;
};

using relay_design_row = campaign_design<no_validation>;
using campaign_point = campaign_point_of<relay_identification, no_validation>;
using campaign_table = campaign_table_of<relay_identification, no_validation>;

// A design from an identified point, scored on the (known) plant's sampled loop.
relay_design_row design_and_verify(const relay_identification& id, nyquist_estimator estimator,
                                   double phase_margin_deg, const first_order_plant& plant);

// The grid delays x phase margins on a simulated plant. Delays that do not
// settle stay in the table with experiment.settled = false and no designs.
campaign_table run_campaign(const first_order_plant& plant, const relay_experiment_config& base,
                            const std::vector<int>& loop_delays_samples, const std::vector<double>& phase_margins_deg,
                            nyquist_estimator estimator, const relay_settle_rule& rule = {});

// ---- seed 1 step 5: the delay for a bandwidth, by bisection ----------------
//
// Longer inserted delays identify points of lower frequency, and the designs on
// them are slower: seed 1's step 5 searches the delay M whose design just meets
// a required bandwidth. One bisection serves every way of getting a probe's
// bandwidth: search_delay_for_bandwidth below (the relay simulated on a known
// plant, the design verified on it) and the rig's search (rig/campaign.cpp: the
// relay test over the bus, the design's bandwidth on the model fitted to the
// points identified so far, never the truth).

// One experiment of a search: the -3 dB bandwidth of the design at its delay.
struct delay_probe {
  int loop_delay_samples = 0;
  std::optional<double> bandwidth_rad_s;  // empty: no design there (why_none says why)
  std::string why_none;
};

struct delay_search_outcome {
  bool found = false;
  std::string failure_reason;  // not found: why
  int loop_delay_samples = 0;  // found: the longest delay whose design meets the target
  std::vector<delay_probe> probes;  // every experiment run, in order
  // The probes' bandwidths do not increase with the delay (the bisection's
  // assumption); false means the answer may not be the longest such delay.
  bool monotone = true;
};

// Whether the probes' bandwidths, taken in delay order, never increase (probes
// without a bandwidth are passed over).
bool bandwidth_non_increasing(const std::vector<delay_probe>& probes);

// The largest whole-sample delay M in [m_min, m_max] whose design has a -3 dB
// bandwidth >= the target, by bisection assuming the bandwidth decreases with M
// (checked on the probes: `monotone`). `probe(M)` runs the experiment at M and
// returns its probe; it is called once per delay: m_min first (if it misses the
// target, nothing does), then m_max, then the midpoints. A probe without a
// bandwidth counts as missing the target. Throws std::invalid_argument unless
// 0 <= m_min <= m_max.
delay_search_outcome bisect_delay_for_bandwidth(const std::function<delay_probe(int loop_delay_samples)>& probe,
                                                double target_bandwidth_rad_s, int m_min, int m_max);

// seed 1 step 5 on a simulated known plant: the bisection with each probe's
// design verified on the plant's true sampled loop.
struct target_search_result : delay_search_outcome {
  using probe = delay_probe;
  relay_identification identification;  // found: the experiment at loop_delay_samples
  relay_design_row design;              // and its design
};
target_search_result search_delay_for_bandwidth(const first_order_plant& plant, const relay_experiment_config& base,
                                                double phase_margin_deg, nyquist_estimator estimator,
                                                double target_bandwidth_rad_s, int m_min, int m_max,
                                                const relay_settle_rule& rule = {});

}  // namespace relayrig::tuner
