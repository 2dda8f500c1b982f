#include "plantsim/faults.hpp"

#include <cmath>
#include <cstdio>

namespace relayrig::plantsim {
namespace {

using F = scenario_fault_t;

std::string number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

}  // namespace

std::string scenario_refusal(const scenario_t& s, const plant_config& config) {
  if (std::string r = bus::scenario_faults_refusal(s); !r.empty()) return r;
  const bool drive = config.machine != machine_kind::first_order;
  for (int i = 0; i < s.num_faults; ++i) {
    const scenario_fault_t& f = s.faults[i];
    const std::string at = "faults[" + std::to_string(i) + "].";
    const char* kind = bus::fault_kind_name(f.kind);
    if (!drive && !bus::is_message_fault(f.kind))
      return at + "kind: expected a message fault or controller_silent on the single-channel plant '" + config.name +
             "' (it has no phase sensors, phases, DC link or shaft), got " + kind;
    if (!drive && f.when != F::WHEN_ARMED)
      return at + "when: expected armed on the single-channel plant '" + config.name +
             "' (it has no speed or phase current), got " + bus::fault_when_name(f.when);
    if (f.kind == F::KIND_DC_LINK_STEP && !(config.inverter.dc_link_v + f.value > 0))
      return at + "value: expected a DC-link step that leaves the source above 0 V (the link is " +
             number(config.inverter.dc_link_v) + " V), got " + number(f.value);
  }
  return {};
}

void fault_injector::load(const scenario_t& s, std::int64_t now, double sample_time_s) {
  request_id_ = s.request_id;
  count_ = s.num_faults < 0 ? 0 : (s.num_faults > bus::kMaxScenarioFaults ? bus::kMaxScenarioFaults : s.num_faults);
  awaiting_condition_ = 0;
  for (int i = 0; i < bus::kMaxScenarioFaults; ++i) {
    fault_slot& sl = slots_[static_cast<std::size_t>(i)];
    sl = fault_slot{};
    if (i >= count_) continue;
    sl.spec = s.faults[i];
    // Armed at the first step boundary at or after at_s (the 1e-9 keeps a time
    // that is a whole number of periods, like 0.0008 s at 80 us, on its step).
    sl.armed_step = now + static_cast<std::int64_t>(std::ceil(sl.spec.at_s / sample_time_s - 1e-9));
    if (sl.spec.when != F::WHEN_ARMED) ++awaiting_condition_;
  }
  recompute_effects();
}

int fault_injector::update(std::int64_t step, double speed_rad_s, double peak_current_a) {
  int activated = 0;
  for (int i = 0; i < count_; ++i) {
    fault_slot& sl = slots_[static_cast<std::size_t>(i)];
    if (sl.active_step >= 0 || step < sl.armed_step) continue;
    const auto& f = sl.spec;
    const bool holds = f.when == F::WHEN_ARMED ||
                       (f.when == F::WHEN_SPEED_ABOVE && std::abs(speed_rad_s) > f.threshold) ||
                       (f.when == F::WHEN_CURRENT_ABOVE && peak_current_a > f.threshold);
    if (!holds) continue;
    sl.active_step = step;
    if (f.when != F::WHEN_ARMED) --awaiting_condition_;
    ++activated;
  }
  if (activated > 0) {
    activations_ += activated;
    recompute_effects();
  }
  return activated;
}

void fault_injector::recompute_effects() {
  sensors_ = sensor_faults{};
  latency_steps_ = 0;
  silent_ = false;
  open_phase_ = -1;
  dc_step_v_ = 0;
  torque_step_nm_ = 0;
  double keep = 1.0, single = 1.0;  // probabilities that no drop / no duplicate fault acts
  for (int i = 0; i < count_; ++i) {
    const fault_slot& sl = slots_[static_cast<std::size_t>(i)];
    if (sl.active_step < 0) continue;
    const auto& f = sl.spec;
    if (bus::is_sensor_fault(f.kind)) {
      reading_fault* targets[3] = {nullptr, nullptr, nullptr};
      switch (f.signal) {
        case F::SIGNAL_IA: targets[0] = &sensors_.current[0]; break;
        case F::SIGNAL_IB: targets[0] = &sensors_.current[1]; break;
        case F::SIGNAL_IC: targets[0] = &sensors_.current[2]; break;
        case F::SIGNAL_CURRENTS:
          for (int k = 0; k < 3; ++k) targets[k] = &sensors_.current[static_cast<std::size_t>(k)];
          break;
        case F::SIGNAL_ANGLE: targets[0] = &sensors_.angle; break;
        default: targets[0] = &sensors_.dc_link; break;
      }
      for (reading_fault* r : targets) {
        if (!r) continue;
        switch (f.kind) {
          case F::KIND_SENSOR_OFFSET: r->offset += f.value; break;
          case F::KIND_SENSOR_GAIN: r->gain *= f.value; break;
          case F::KIND_SENSOR_STUCK: r->stuck = true, r->stuck_value = f.value; break;
          default: r->noise_rms = std::hypot(r->noise_rms, f.value); break;
        }
      }
      continue;
    }
    switch (f.kind) {
      case F::KIND_MESSAGE_DROP: keep *= 1.0 - f.value; break;
      case F::KIND_MESSAGE_DUPLICATE: single *= 1.0 - f.value; break;
      case F::KIND_MESSAGE_LATENCY: latency_steps_ += static_cast<int>(f.value); break;
      case F::KIND_CONTROLLER_SILENT: silent_ = true; break;
      case F::KIND_OPEN_PHASE: open_phase_ = f.signal - F::SIGNAL_IA; break;
      case F::KIND_DC_LINK_STEP: dc_step_v_ += f.value; break;
      case F::KIND_LOAD_TORQUE_STEP: torque_step_nm_ += f.value; break;
      default: break;
    }
  }
  if (latency_steps_ > bus::kMaxFaultLatencySteps) latency_steps_ = bus::kMaxFaultLatencySteps;
  drop_p_ = 1.0 - keep;
  duplicate_p_ = 1.0 - single;
}

int fault_injector::copies() {
  // A draw only while a fault needs one, so that the stream is the same for the
  // same faults whatever came before.
  if (drop_p_ > 0.0 && link_rng_.uniform_open0() <= drop_p_) return ++dropped_, 0;
  if (duplicate_p_ > 0.0 && link_rng_.uniform_open0() <= duplicate_p_) return ++duplicated_, 2;
  return 1;
}

}  // namespace relayrig::plantsim
