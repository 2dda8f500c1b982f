// Configurations for the plantsim tests, written out in full so that each test
// states the machine it checks (rather than depending on preset values that may
// be retuned).
#pragma once

#include <nlohmann/json.hpp>

#include "plantsim/params.hpp"

namespace relayrig::plantsim::test {

/// Surface PMSM (the EMA preset's electrical values), no sensor imperfections.
inline nlohmann::json pmsm_json() {
  return {{"machine", "pmsm"},     {"sample_time_s", 80e-6},   {"substeps", 4},
          {"rs_ohm", 0.5},         {"ld_h", 0.002},            {"lq_h", 0.002},
          {"flux_wb", 0.04},       {"pole_pairs", 10},         {"inertia_kgm2", 5e-4},
          {"friction_nms", 1e-4},  {"coulomb_friction_nm", 0}, {"dc_link_v", 270},
          {"current_full_scale_a", 50}, {"over_current_a", 60}, {"over_speed_rad_s", 1000},
          {"over_voltage_v", 400}};
}

/// The DC load machine of the dc-load preset, clutched rigidly at start.
inline nlohmann::json with_dc_load(nlohmann::json j) {
  j["load_ra_ohm"] = 2.5;
  j["load_la_h"] = 0.025;
  j["load_ke_vs_rad"] = 2.0;
  j["load_inertia_kgm2"] = 0.04;
  j["load_friction_nms"] = 0.002;
  j["load_resistance_ohm"] = 20;
  j["load_connected"] = true;
  return j;
}

/// A 1 mF-class capacitor DC link fed by a one-way rectifier (0.2 ohm) with a brake chopper.
inline nlohmann::json with_capacitor_link(nlohmann::json j, double capacitance_f, double brake_on_v, double brake_off_v,
                                          double brake_resistance_ohm) {
  j["dc_link_capacitor"] = true;
  j["capacitance_f"] = capacitance_f;
  j["source_resistance_ohm"] = 0.2;
  j["brake_on_v"] = brake_on_v;
  j["brake_off_v"] = brake_off_v;
  j["brake_resistance_ohm"] = brake_resistance_ohm;
  return j;
}

inline plant_config config(const nlohmann::json& j) { return parse_preset(j, "test"); }

}  // namespace relayrig::plantsim::test
