// Parameters of the simulated drive hardware. Parameters are not state: they
// are read once from a preset, validated at construction (the offending field
// and value named in the error), and then only read by the models.
//
// Preset JSON keys are flat and carry their unit in the name (docs/plantsim.md
// lists every key). Not real-time: parsing allocates.
#pragma once

#include <array>
#include <stdexcept>
#include <string>

#include <nlohmann/json_fwd.hpp>

#include "control/first_order_plant.hpp"

namespace relayrig::plantsim {

/// A preset that cannot describe real hardware; what() names the field, the
/// value and what was expected.
class preset_error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class machine_kind { pmsm, pmfsm, first_order };
enum class coupling_kind { rigid, compliant };
enum class clutch_kind {
  momentum,     // connects at once; momentum conserved, kinetic energy loss booked
  equal_speed,  // connects only once the two speeds agree within a tolerance
};

/// Synchronous machine in the rotor dq frame, amplitude-invariant Park transform.
struct machine_params {
  double rs_ohm = 0;               // [ohm] stator phase resistance
  double ld_h = 0;                 // [H] d-axis inductance
  double lq_h = 0;                 // [H] q-axis inductance (= ld_h for a surface PM)
  double flux_wb = 0;              // [Wb] PM flux linkage, peak per phase (fundamental)
  int pole_pairs = 0;              // [1]
  double inertia_kgm2 = 0;         // [kg m^2] rotor only
  double friction_nms = 0;         // [N m s/rad] viscous
  double coulomb_friction_nm = 0;  // [N m] dry friction magnitude
  double coulomb_band_rad_s = 0.05;// [rad/s] speed below which dry friction is linear (regularised sign)
  // PMFSM: back-EMF harmonics and cogging, all from one co-energy (drive_model.hpp)
  double flux_h5_wb = 0;           // [Wb] 5th harmonic of the phase PM flux linkage, peak
  double flux_h7_wb = 0;           // [Wb] 7th harmonic of the phase PM flux linkage, peak
  double cogging_torque_nm = 0;    // [N m] cogging torque amplitude
  int cogging_order_per_rev = 0;   // [1] cogging periods per mechanical revolution (LCM(slots, rotor teeth))
  double cogging_phase_rad = 0;    // [rad] phase of the cogging torque at theta_m = 0
};

/// DC machine on the shaft, generating into a load resistor.
struct load_machine_params {
  bool present = false;
  double ra_ohm = 0;                // [ohm] armature resistance
  double la_h = 0;                  // [H] armature inductance
  double ke_vs_rad = 0;             // [V s/rad] back-EMF constant; k_t = k_e [N m/A] (SI)
  double inertia_kgm2 = 0;          // [kg m^2] DC machine's own inertia
  double friction_nms = 0;          // [N m s/rad] its viscous friction
  double resistance_ohm = 0;        // [ohm] load resistor on the armature (scenario may change it)
  bool connected_at_start = false;  // clutch state after a reset
  coupling_kind coupling = coupling_kind::rigid;
  double stiffness_nm_rad = 0;      // [N m/rad] compliant coupling only
  double damping_nms_rad = 0;       // [N m s/rad] compliant coupling only
  clutch_kind clutch = clutch_kind::momentum;
  double clutch_speed_tolerance_rad_s = 0.5;  // [rad/s] equal-speed clutch only
  double max_speed_rad_s = 0;       // [rad/s] rated limit of the DC machine (reported; 0 = none)
};

/// Two-level inverter, average model, and its DC link.
struct inverter_params {
  double dc_link_v = 0;              // [V] nominal DC-link voltage (stiff link), or source voltage
  int converter_delay_steps = 1;     // command acts this many periods after its sensors (0 or 1)
  double dead_time_s = 0;            // [s] per leg; 0 = ideal
  double dead_time_band_a = 0.05;    // [A] current band over which the dead-time error changes sign
  bool dc_link_capacitor = false;    // false = stiff source
  double capacitance_f = 0;          // [F] DC-link capacitor
  double source_resistance_ohm = 0;  // [ohm] of the one-way diode rectifier feeding the link
  double brake_on_v = 0;             // [V] brake chopper switches on above this
  double brake_off_v = 0;            // [V] and off below this
  double brake_resistance_ohm = 0;   // [ohm] brake resistor
};

/// Sensors as the DSP sees them, sampled once per PWM period.
struct sensor_params {
  std::array<double, 3> current_gain_error{};  // [1] relative gain error of each phase sensor
  std::array<double, 3> current_offset_a{};    // [A] offset of each phase sensor
  double current_noise_a = 0;                  // [A] Gaussian noise, standard deviation
  double current_full_scale_a = 0;             // [A] ADC range +-full scale
  int adc_bits = 12;                           // [1]
  int resolver_bits = 12;                      // [1] per electrical revolution
  double resolver_noise_rad = 0;               // [rad] Gaussian noise, standard deviation
  // [rad] electrical, in [-pi, pi]: the resolver's mounting offset, what it reads with the rotor's d axis
  // at the stator's phase a (the firmware finds it by aligning the rotor: MODE_ALIGN_ANGLE).
  double resolver_offset_rad = 0;
  double dc_link_noise_v = 0;                  // [V] Gaussian noise of the DC-link measurement
};

/// Protection independent of the controller.
struct protection_params {
  double over_current_a = 0;    // [A] phase current magnitude
  double over_speed_rad_s = 0;  // [rad/s] mechanical
  double over_voltage_v = 0;    // [V] DC link
  double under_voltage_v = 0;   // [V] DC link, capacitor link only (0 = no under-voltage trip)
};

struct plant_config {
  std::string name;              // preset name or file name
  machine_kind machine = machine_kind::pmsm;
  std::string description;
  std::string source;            // where the values come from
  double sample_time_s = 80e-6;  // [s] control period T_s
  int substeps = 4;              // RK4 substeps per period
  machine_params motor;
  load_machine_params load;
  inverter_params inverter;
  sensor_params sensors;
  protection_params protection;
  control::first_order_plant first_order;  // generic single-channel plant k/(s + p) e^{-h s}
  std::string parameters_json;   // the validated preset, as JSON (for display and ground truth)
};

/// Reads and validates a preset. Missing, non-finite, zero or negative physical
/// parameters and unknown keys throw preset_error naming the field and value.
plant_config parse_preset(const nlohmann::json& j, const std::string& name);

const char* to_string(machine_kind k);

}  // namespace relayrig::plantsim
