#pragma once
// Relay tuning campaigns on a simulated plant: one experiment per inserted delay,
// one design per phase margin (seed 1 Tables 1 and 2), and the paper's step 5,
// the search for the delay whose design meets a requested bandwidth.
#include <optional>
#include <string>
#include <vector>

#include "tuner/model_fit.hpp"
#include "tuner/nyquist_design.hpp"
#include "tuner/relay_simulation.hpp"

namespace relayrig::tuner {

enum class nyquist_estimator { describing_function, fourier };

// One relay experiment and what it identifies.
struct relay_identification {
  relay_experiment_config config;
  relay_simulation_result experiment;
  nyquist_point describing_function;  // seed 1 eq. 13 from the period and relay-input peak
  nyquist_point fourier;              // first-harmonic estimate
  nyquist_point truth;                // exact ZOH-discretised plant response at omega
  const nyquist_point& point(nyquist_estimator e) const {
    return e == nyquist_estimator::fourier ? fourier : describing_function;
  }
};

// Runs the experiment; experiment.settled is false (with a reason) if it did not settle.
relay_identification identify_by_relay(const first_order_plant& plant, const relay_experiment_config& config,
                                       const relay_settle_rule& rule = {});

// A design from an identified point, verified on the (known) plant.
struct relay_design_row {
  double phase_margin_deg = 0.0;
  pi_design design;
  std::optional<double> achieved_phase_margin_deg;  // of C(s) P(s) e^{-s(H + T_s/2)}
  std::optional<double> achieved_bandwidth_rad_s;   // -3 dB of the same loop closed
};
relay_design_row design_and_verify(const relay_identification& id, nyquist_estimator estimator,
                                   double phase_margin_deg, const first_order_plant& plant);

struct campaign_point {
  int loop_delay_samples = 0;
  relay_identification identification;
  std::vector<relay_design_row> designs;  // one per phase margin, in the order given
};

struct campaign_table {
  std::vector<campaign_point> points;
  // Model fitted to the settled points' Fourier estimates (at least 2 needed);
  // the source of the seed 1 eq. 6 predictions of zeta and omega_n.
  std::optional<model_fit_result> model;
};

// The grid delays x phase margins. Delays that do not settle stay in the table
// with experiment.settled = false and no designs.
campaign_table run_campaign(const first_order_plant& plant, const relay_experiment_config& base,
                            const std::vector<int>& loop_delays_samples, const std::vector<double>& phase_margins_deg,
                            nyquist_estimator estimator, const relay_settle_rule& rule = {});

// seed 1 step 5: the largest inserted delay M in [m_min, m_max] (whole samples)
// whose design still has a -3 dB bandwidth >= the target; longer delays give
// slower designs, so this is the design that meets the target most closely. By
// bisection, assuming the bandwidth decreases with M (checked on the probes: `monotone`).
struct target_search_result {
  bool found = false;
  std::string failure_reason;
  int loop_delay_samples = 0;
  relay_identification identification;
  relay_design_row design;
  struct probe {
    int loop_delay_samples;
    std::optional<double> bandwidth_rad_s;  // empty: not settled or unreachable
  };
  std::vector<probe> probes;  // every experiment run, in order
  // The probes' bandwidths do not increase with the delay (the bisection's
  // assumption); false means the answer may not be the longest such delay.
  bool monotone = true;
};
target_search_result search_delay_for_bandwidth(const first_order_plant& plant, const relay_experiment_config& base,
                                                double phase_margin_deg, nyquist_estimator estimator,
                                                double target_bandwidth_rad_s, int m_min, int m_max,
                                                const relay_settle_rule& rule = {});

}  // namespace relayrig::tuner
