// Offline runs of the plant, no bus: what the `open-loop` and `bench` commands
// compute, as library functions (the CLI only parses and prints). Not real-time.
#pragma once

#include <nlohmann/json.hpp>

#include "plantsim/params.hpp"
#include "plantsim/plant.hpp"

namespace relayrig::plantsim {

struct open_loop_result {
  double speed_rad_s = 0;  // mechanical
  double id_a = 0, iq_a = 0;
  double torque_nm = 0;    // electromagnetic
  double time_s = 0;
  std::int64_t steps = 0;
  energy_account energy;
};

/// Constant v_d, v_q from rest, load machine disconnected, ideal inverter (no
/// limit, dead time or delay), for round(duration / T_s) periods. Throws
/// preset_error for a first-order preset.
open_loop_result run_open_loop(const plant_config& c, double vd_v, double vq_v, double duration_s);
nlohmann::json to_json(const open_loop_result& r);

/// CPU cost of one control period per model configuration (median of repeats).
nlohmann::json run_bench(int periods, int repeats);

}  // namespace relayrig::plantsim
