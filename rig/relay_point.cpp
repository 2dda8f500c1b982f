#include "rig/relay_point.hpp"

#include <algorithm>
#include <cmath>
#include <memory>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "rig/campaign_json.hpp"
#include "rig/experiment_checks.hpp"
#include "rig/preparation.hpp"
#include "rig/step_metrics.hpp"
#include "tuner/discrete_plant.hpp"
#include "tuner/speed_loop_model.hpp"

namespace relayrig::rig {
namespace {

// The loop the campaign tunes, as the plant's ground truth describes it:
// first-order plants directly; a machine's current loop at standstill as
// 1/(L s + R) with the converter's delay as dead time. Null when unknown
// (the speed loop depends on the current loop's design).
std::optional<tuner::first_order_plant> true_loop_plant(const ground_truth_t& g, const std::string& loop) {
  const double delay = g.converter_delay_steps * g.sample_time_s;
  if (g.machine == "first-order") return tuner::first_order_plant{g.k, g.p, g.dead_time_s + delay};
  if (loop == "current_d" && g.ld_h > 0) return tuner::first_order_plant{1.0 / g.ld_h, g.rs_ohm / g.ld_h, delay};
  if (loop == "current_q" && g.lq_h > 0) return tuner::first_order_plant{1.0 / g.lq_h, g.rs_ohm / g.lq_h, delay};
  return std::nullopt;
}

// The true speed loop (tuner/speed_loop_model.hpp) from the plant's ground truth
// (its parameters, the clutch in the plant's status, the scenario's load
// resistor) and the controller's acknowledged settings: its sample times and
// the command in force (current gains, reference w_0). Null for a machine
// without the fields, or a compliant coupling (not modelled).
std::optional<tuner::speed_loop_model> true_speed_loop(const ground_truth_t& g, const plant_status_t* status,
                                                       const ctrl_ack_t& ack) {
  if (g.machine != "pmsm" && g.machine != "pmfsm") return std::nullopt;
  const nlohmann::json p = nlohmann::json::parse(g.parameters_json, nullptr, false);
  if (!p.is_object()) return std::nullopt;
  tuner::speed_loop_truth t;
  t.rs_ohm = g.rs_ohm;
  t.ld_h = g.ld_h;
  t.lq_h = g.lq_h;
  t.flux_wb = g.flux_wb;
  t.pole_pairs = g.pole_pairs;
  t.inertia_kgm2 = g.inertia_kgm2;  // rotor + load machine if clutched
  t.friction_nms = g.friction_nms;
  t.coulomb_friction_nm = p.value("coulomb_friction_nm", 0.0);
  t.converter_delay_steps = g.converter_delay_steps;
  t.load_connected = status && status->load_connected && p.contains("load_ke_vs_rad");
  if (t.load_connected) {
    if (p.value("load_coupling", std::string("rigid")) != "rigid") return std::nullopt;
    t.load_ke_vs_rad = p.value("load_ke_vs_rad", 0.0);
    t.load_ra_ohm = p.value("load_ra_ohm", 0.0);
    t.load_la_h = p.value("load_la_h", 0.0);
    t.load_resistance_ohm = kLoadResistanceOhm;
  }
  t.current_sample_time_s = ack.current_sample_time_s;
  t.speed_loop_divider = ack.current_sample_time_s > 0
                             ? static_cast<int>(std::llround(ack.speed_sample_time_s / ack.current_sample_time_s))
                             : 0;
  t.current_kp = ack.applied.current_kp;
  t.current_ki = ack.applied.current_ki;
  t.speed_rad_s = ack.applied.reference;
  // A resolver offset the controller has not calibrated out (contract 5: the
  // plant's in its ground truth, the controller's in its acknowledgement) turns
  // the controller's d-q frame against the rotor's.
  t.frame_error_rad = wrap_angle_rad(g.resolver_offset_rad - ack.angle_offset_rad);
  if (!t.why_invalid().empty()) return std::nullopt;
  return tuner::speed_loop_model(t);
}

}  // namespace

void identify_relay_test(bus_relay_point& p, const campaign_request& request, const tuner::relay_record& record,
                         const std::optional<ground_truth_t>& truth, const plant_status_t* status,
                         const ctrl_ack_t& ack) {
  const bool speed_loop = request.loop == "speed";
  tuner::relay_analysis_options opt;
  opt.sample_time_s = p.sample_time_s;
  opt.loop_delay_s = p.delay_samples * p.sample_time_s;
  opt.filter_tc_s = p.filter_tc_s;
  p.analysis = tuner::analyze_relay_record(record, opt);
  if (!p.identified() && speed_loop && !record.plant_output.empty() && record.plant_output.back() < request.speed_rad_s &&
      !record.relay_output.empty()) {
    // The relay switches only once the shaft passes w_0: i_q* = bias + U did not get it there.
    p.analysis.failure_reason += fmt::format(
        "; the shaft reached only {:.4g} rad/s of w_0 = {:.4g} rad/s with i_q* = relay_bias + U = {:.4g} A: a load "
        "needs relay_bias near the current that holds w_0", record.plant_output.back(), request.speed_rad_s,
        record.relay_output.back());
  }
  if (!p.identified()) return;
  const tuner::nyquist_point& chosen = *p.chosen();
  // Ground truth (never used to tune): the plant's exact sampled response
  // (the speed loop's: the sampled loop as the firmware runs it, built from
  // the ground truth and the settings the relay test was acknowledged with).
  if (const auto& g = truth) {
    if (speed_loop) {
      if (auto m = true_speed_loop(*g, status, ack)) {
        const auto& t = m->truth();
        speed_operating_point op{request.speed_rad_s, t.operating_current_a(), t.inertia_kgm2,
                                 t.equivalent_damping_nms(), t.load_connected, std::nullopt};
        if (!record.relay_output.empty()) {
          const auto [lo, hi] = std::minmax_element(record.relay_output.begin(), record.relay_output.end());
          op.iq0_a_measured = 0.5 * (*lo + *hi);
        }
        p.operating_point = op;
        p.truth_loop = std::make_shared<tuner::sampled_speed_loop>(std::move(*m));
      }
    } else if (const auto plant = true_loop_plant(*g, request.loop)) {
      p.truth_loop = std::make_shared<tuner::sampled_plant_loop>(*plant, p.sample_time_s);
    }
  }
  if (p.truth_loop)
    p.truth = tuner::to_nyquist_point(chosen.omega_rad_s, p.truth_loop->response(chosen.omega_rad_s));
  // A relay that saturated in practice identifies a point of the clipped
  // loop, not of the plant: flagged, and nothing designed on it. The speed
  // loop's relay runs about (i_q0, w_0): symmetric about them.
  tuner::relay_record about_operating_point;
  if (speed_loop) {
    about_operating_point = record;
    for (double& y : about_operating_point.plant_output) y -= request.speed_rad_s;
  }
  p.saturation =
      check_relay_saturation(speed_loop ? about_operating_point : record, p.analysis, speed_loop ? 0.0 : request.relay_bias);
}

step_validation measure_validation(const campaign_request& request, const tuner::relay_record& record,
                                   double step_amplitude, double sample_time_s, const bus_design& d) {
  step_validation v;
  v.measured = measure_step(record.plant_output, step_amplitude, sample_time_s);
  v.step_amplitude = step_amplitude;
  if (request.loop == "speed" && !record.plant_input.empty()) {
    double peak = 0.0;
    for (const double i : record.plant_input) peak = std::max(peak, std::abs(i - record.plant_input.front()));
    v.peak_current_step_a = peak;
    if (d.scored && d.scored->peak_input_per_unit_step)
      v.predicted_peak_current_step_a = *d.scored->peak_input_per_unit_step * std::abs(step_amplitude);
  }
  return v;
}

void identified_band::add(const bus_relay_point& p) {
  if (!p.usable()) return;
  omega_min_rad_s = std::min(omega_min_rad_s, p.chosen()->omega_rad_s);
  omega_max_rad_s = std::max(omega_max_rad_s, p.chosen()->omega_rad_s);
  last_truth = p.truth_loop;
}

nlohmann::json identified_band::truth_curve() const {
  if (!last_truth || !(omega_max_rad_s > 0.0)) return nullptr;
  return truth_curve_json(*last_truth, omega_min_rad_s, omega_max_rad_s);
}

std::vector<campaign_design_summary> design_summaries(
    const tuner::campaign_table_of<bus_relay_point, step_validation>& table) {
  std::vector<campaign_design_summary> out;
  for (const auto& pt : table.points)
    for (const auto& d : pt.designs) {
      if (!d.design.reachable) continue;
      campaign_design_summary s;
      s.point_index = pt.identification.index;
      s.delay_samples = pt.loop_delay_samples;
      s.phase_margin_deg = d.phase_margin_deg;
      s.gains = d.design.gains;
      if (d.validation) {
        s.measured_overshoot_pct = d.validation->measured.overshoot_pct;
        s.measured_rise_time_s = d.validation->measured.rise_time_s;
      }
      if (table.model) s.model_bandwidth_rad_s = model_bandwidth_rad_s(table.model->model, d.design.gains);
      out.push_back(s);
    }
  return out;
}

}  // namespace relayrig::rig
