#pragma once
// Analysis of a sampled relay experiment (seed 1, Fig. 5): settling detection,
// period and amplitude, and two estimators of the plant's Nyquist point.
// Pure functions: the sample time is an argument, nothing is read or printed.
#include <complex>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "tuner/plant.hpp"

namespace relayrig::tuner {

// Phase of a complex response placed in (-2 pi, 0], the range of a lagging plant
// with up to one revolution of delay (the CLI contract's range).
double lagging_phase_rad(std::complex<double> response);
nyquist_point to_nyquist_point(double omega_rad_s, std::complex<double> response);

// seed 1 eq. 13, the describing-function point: the relay oscillates at the
// critical point of F(s) P(s), F(s) = e^{-tau s}/(T_f s + 1) (eq. 8), so
//   phi = -pi + tau omega + arctan(T_f omega),  A = pi a / (4 u) sqrt(1 + (T_f omega)^2),
// with a the peak of the relay input and u the relay amplitude. The continuous
// arctan(T_f omega) is used as in the paper even when the filter is a Tustin
// discretisation; T_f = 0 means no filter.
nyquist_point describing_function_point(double omega_rad_s, double relay_input_amplitude, double relay_amplitude,
                                        double delay_s, double filter_tc_s);

// First harmonic X(omega) = sum_n x[n] e^{-j omega n T_s} over [first, first + count).
std::complex<double> first_harmonic(std::span<const double> x, std::size_t first, std::size_t count,
                                    double omega_rad_s, double sample_time_s);

// First-harmonic (Fourier) estimate: Y(omega)/U(omega) of plant output over plant
// input on whole periods [first, first + count) with omega = 2 pi periods/(count T_s).
// For a sampled linear plant in periodic steady state this equals the exact
// ZOH-discretised response (the DFT of a periodic convolution is the product).
std::complex<double> fourier_response(std::span<const double> plant_input, std::span<const double> plant_output,
                                      std::size_t first, std::size_t count, double omega_rad_s,
                                      double sample_time_s);

// A recorded relay test, one value per sample.
struct relay_record {
  std::vector<double> relay_output;  // u[n] = +-U [plant input unit]
  std::vector<double> relay_input;   // ef[n]: the signal the relay switches on (after delay and filter)
  std::vector<double> plant_input;   // what reached the plant (u plus any load); empty: = relay_output
  std::vector<double> plant_output;  // y[n] [plant output unit]
};

struct relay_analysis_options {
  double sample_time_s = 0.0;       // [s] T_s (required, > 0)
  double loop_delay_s = 0.0;        // [s] tau inserted in the loop (for eq. 13)
  double filter_tc_s = 0.0;         // [s] T_f of the loop filter, 0 = none (for eq. 13)
  double settle_rel_tol = 0.02;     // cycle-to-cycle relative change of period and amplitude counted as settled
  int min_clean_cycles = 3;         // settled cycles needed at the end of the record
  std::size_t max_samples = 1000000;  // only the first max_samples samples are searched
  // A relay-output excursion shorter than this is measurement chatter (noise at a
  // zero crossing of a relay without hysteresis) and is removed.
  int min_half_period_samples = 2;
};

// Why an analysis has no answer.
enum class relay_failure { none, bad_record, no_oscillation, too_few_cycles, not_settled };

struct relay_quality {
  int clean_cycles = 0;               // settled cycles used for the estimates (later half of the run)
  double period_spread_rel = 0.0;     // (max - min)/mean of the cycle periods used
  double amplitude_spread_rel = 0.0;  // (max - min)/mean of the cycle amplitudes used
  // max |G_cycle - G| / |G| over the per-cycle Fourier estimates: how well the
  // record fits a linear plant in periodic steady state (0 for an exact one).
  double fourier_spread_rel = 0.0;
  // Share of the plant output's AC power in the first harmonic (1 = sinusoid);
  // the describing function assumes it is near 1.
  double output_first_harmonic_share = 0.0;
  int chatter_removed = 0;  // relay-output excursions removed as chatter
};

struct relay_analysis {
  relay_failure failure = relay_failure::none;
  std::string failure_reason;  // names the quantity and what was expected
  double period_samples = 0.0;     // mean over the clean cycles (both halves)
  double half_period_high_samples = 0.0;  // mean time at +U (differs from low under a bias)
  double half_period_low_samples = 0.0;   // mean time at -U
  double amplitude = 0.0;          // (max - min)/2 of the relay input over the clean cycles, mean
  double bias = 0.0;               // (max + min)/2 of the relay input, mean
  double relay_amplitude = 0.0;    // U = (max - min)/2 of the relay output
  std::size_t first_sample = 0;    // the clean cycles span [first_sample, first_sample + span_samples)
  std::size_t span_samples = 0;
  std::optional<nyquist_point> describing_function;  // seed 1 eq. 13
  std::optional<nyquist_point> fourier;              // first-harmonic estimate
  relay_quality quality;
  bool ok() const { return failure == relay_failure::none; }
};

// Detects the settled oscillation at the end of the record (the last run of at
// least min_clean_cycles cycles, rising relay switch to rising relay switch,
// whose period and amplitude change by less than settle_rel_tol from cycle to
// cycle, or from one cycle to the one after next: a pattern of two alternating cycles) and estimates the
// Nyquist point from the later half of that run (at least min_clean_cycles). Never throws on bad data: a non-finite sample, a
// constant relay output or too few settled cycles give a failure with a reason.
relay_analysis analyze_relay_record(const relay_record& record, const relay_analysis_options& options);

}  // namespace relayrig::tuner
