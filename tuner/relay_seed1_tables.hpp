#pragma once
// Seed 1 (Wang et al., "PI controller relay auto-tuning using delay and phase
// margin in PMSM drives", 2014) section 4.1: the simulation study's setting and
// its Tables 1 and 2 exactly as printed, the reference the reproduction (CLI
// `reproduce seed1-*`) and the tests compare against. What each column really is
// is in docs/method-relay.md ("Errata").
#include "tuner/plant.hpp"
#include "tuner/relay_simulation.hpp"

namespace relayrig::tuner::seed1 {

inline constexpr double sample_time_s = 80e-6;        // [s] 12.5 kHz current loop (section 4.2)
inline constexpr double filter_tc_s = sample_time_s / 0.3;  // [s] eq. 19 with lg 0.5 ~ -0.3 (errata)
inline constexpr first_order_plant plant{500.0, 250.0, 0.0};  // eq. 25: k = 500, p = 250

// The relay loop of the study: Tustin filter, M samples of inserted delay.
inline relay_experiment_config relay_config(int delay_samples, double relay_amplitude = 5.0) {
  relay_experiment_config c;
  c.sample_time_s = sample_time_s;
  c.relay_amplitude = relay_amplitude;  // the identified point does not depend on it (linear plant)
  c.loop_delay_samples = delay_samples;
  c.filter_tc_s = filter_tc_s;
  c.filter = loop_filter::tustin;
  return c;
}

// Table 1 (phi_m = 60 deg): tau [us], omega [Hz], A_omega, phi_omega [rad],
// omega_n [Hz], zeta, "K_i" (printed; = 1/T_i), K_p.
struct table1_row {
  double tau_us, omega_hz, a_omega, phi_omega_rad, omega_n_hz, zeta, ki_printed, kp;
};
inline constexpr table1_row table1[] = {
    {80, 781.25, 0.1307, -1.8293, 886.9, 2.416, 1331, 7.383},  {240, 520.83, 0.2052, -1.6377, 598.7, 1.360, 1606, 4.373},
    {400, 390.63, 0.2757, -1.5794, 436.3, 1.098, 1388, 3.157}, {560, 312.50, 0.3491, -1.5588, 342.3, 0.971, 1164, 2.463},
    {720, 271.74, 0.4048, -1.4842, 300.9, 0.817, 1193, 2.024}};

// Table 2 (the tau = 400 us point of Table 1): phi_m [deg], omega_n [Hz], zeta, "K_i", K_p.
struct table2_row {
  double phase_margin_deg, omega_n_hz, zeta, ki_printed, kp;
};
inline constexpr table2_row table2[] = {{60.0, 437.4, 1.097, 1388, 3.157},
                                        {52.5, 470.1, 0.884, 1848, 2.897},
                                        {45.0, 489.2, 0.703, 2409, 2.588},
                                        {37.5, 513.9, 0.546, 3138, 2.234},
                                        {30.0, 546.5, 0.406, 4161, 1.842}};
inline constexpr int table2_delay_samples = 5;  // tau = 400 us

}  // namespace relayrig::tuner::seed1
