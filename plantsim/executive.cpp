#include "plantsim/executive.hpp"

#include <algorithm>
#include <cmath>

#include "bus/contract.hpp"
#include "plantsim/rng.hpp"

namespace relayrig::plantsim {

const char* to_string(actuation_verdict v) {
  switch (v) {
    case actuation_verdict::accepted: return "accepted";
    case actuation_verdict::duplicate: return "duplicate";
    case actuation_verdict::stale: return "stale";
    case actuation_verdict::future_step: return "answer to a step never published";
    case actuation_verdict::non_finite: return "non-finite command";
    case actuation_verdict::out_of_range: return "command out of range";
  }
  return "?";
}

namespace {
// The link's draws (message drop, duplicate) are a stream of their own, apart
// from the sensors' noise.
constexpr std::uint64_t kLinkStream = 0x11A4'0000'0000'0000ULL;
}  // namespace

plant_executive::~plant_executive() = default;

plant_executive::plant_executive(const plant_config& config, std::uint64_t run_seed)
    : config_(config), run_seed_(run_seed), faults_(experiment_seed(run_seed, 0) ^ kLinkStream) {
  history_step_.fill(-1);
  if (config_.machine == machine_kind::first_order) {
    fo_ = std::make_unique<first_order_plant>(config_);
    delay_ = 0;
  } else {
    drive_ = std::make_unique<drive_plant>(config_);
    sensors_ = std::make_unique<drive_sensors>(config_.sensors, experiment_seed(run_seed_, 0));
    delay_ = config_.inverter.converter_delay_steps;
  }
}

std::int64_t plant_executive::step() const { return drive_ ? drive_->step_index() : fo_->step_index(); }
double plant_executive::time_s() const { return drive_ ? drive_->time_s() : fo_->time_s(); }
std::int32_t plant_executive::faults() const { return drive_ ? drive_->faults() : fo_faults_; }
bool plant_executive::inverter_enabled() const {
  return drive_ ? drive_->inverter_enabled() : fo_faults_ == 0 && last_.enabled;
}

void plant_executive::fill(phase_sensors_t& s) {
  const std::int64_t k = step();
  phase_sample m = sensors_->sample(*drive_);
  phase_history_[static_cast<std::size_t>(k) % kHistory] = m;
  history_step_[static_cast<std::size_t>(k) % kHistory] = k;
  if (const int n = faults_.latency_steps(); n > 0) {
    // The sample of step k - n, or the oldest kept since (a run younger than n steps).
    for (std::int64_t j = k - n; j < k; ++j)
      if (j >= 0 && history_step_[static_cast<std::size_t>(j) % kHistory] == j) {
        m = phase_history_[static_cast<std::size_t>(j) % kHistory];
        break;
      }
  }
  s.step = k;
  s.utime = static_cast<std::int64_t>(std::llround(time_s() * 1e6));
  s.retransmit = 0;
  for (int k = 0; k < 3; ++k) s.phase_current_a[k] = m.phase_current_a[static_cast<std::size_t>(k)];
  s.rotor_angle_rad = m.rotor_angle_rad;
  s.dc_link_v = m.dc_link_v;
  s.fault_flags = faults();
  newest_published_ = s.step;
}

void plant_executive::fill(scalar_sensors_t& s) {
  s.step = step();
  s.utime = static_cast<std::int64_t>(std::llround(time_s() * 1e6));
  s.retransmit = 0;
  const std::int64_t k = step();
  s.y = fo_->output();
  scalar_history_[static_cast<std::size_t>(k) % kHistory] = s.y;
  history_step_[static_cast<std::size_t>(k) % kHistory] = k;
  if (const int n = faults_.latency_steps(); n > 0)
    for (std::int64_t j = k - n; j < k; ++j)
      if (j >= 0 && history_step_[static_cast<std::size_t>(j) % kHistory] == j) {
        s.y = scalar_history_[static_cast<std::size_t>(j) % kHistory];
        break;
      }
  s.fault_flags = fo_faults_;
  newest_published_ = s.step;
}

void plant_executive::bad_command(const char* cause) {
  ++counters_.rejected;
  if (drive_) drive_->latch_fault(bus::kFaultBadCommand, cause);
  else fo_faults_ |= bus::kFaultBadCommand;
  last_ = held_command{};  // inverter disabled, scalar input 0
  newest_ = held_command{};
}

actuation_verdict plant_executive::check_order(std::int64_t j) {
  if (j > newest_published_ || j < 0) {
    bad_command("bad command: answer to a step never published");
    return actuation_verdict::future_step;
  }
  if (j == newest_accepted_) return ++counters_.duplicates, actuation_verdict::duplicate;
  if (j < newest_accepted_) return ++counters_.stale, actuation_verdict::stale;
  return actuation_verdict::accepted;
}

actuation_verdict plant_executive::accept(const phase_actuation_t& a) {
  if (!drive_) {
    bad_command("bad command: phase actuation for a first-order plant");
    return actuation_verdict::out_of_range;
  }
  const std::int64_t j = a.answers_step;
  if (const auto v = check_order(j); v != actuation_verdict::accepted) return v;
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(a.phase_voltage_v[k]) || !std::isfinite(a.duty[k])) {
      bad_command("bad command: non-finite actuation (NaN or Inf)");
      return actuation_verdict::non_finite;
    }
  held_command h;
  h.acts_on_step = j + delay_;
  if (a.inverter_enable == 0) {
    h.drive.command = inverter_command::disabled;
  } else if (a.active_short != 0) {
    h.drive.command = inverter_command::short_circuit;
  } else if (a.command_kind == 1) {
    h.drive.command = inverter_command::pole_voltages;
    for (int k = 0; k < 3; ++k) h.drive.pole_v[k] = a.phase_voltage_v[k];
  } else if (a.command_kind == 2) {
    for (int k = 0; k < 3; ++k)
      if (a.duty[k] < 0.0 || a.duty[k] > 1.0) {
        bad_command("bad command: duty cycle outside [0, 1]");
        return actuation_verdict::out_of_range;
      }
    // Average leg voltage of a duty cycle, on the link voltage of the moment.
    h.drive.command = inverter_command::pole_voltages;
    const double vdc = drive_->dc_link_v();
    for (int k = 0; k < 3; ++k) h.drive.pole_v[k] = (a.duty[k] - 0.5) * vdc;
  } else {
    bad_command("bad command: command_kind is neither 1 (voltages) nor 2 (duties)");
    return actuation_verdict::out_of_range;
  }
  newest_accepted_ = j;
  slot_for(h.acts_on_step) = h;
  newest_ = h;
  ++counters_.accepted;
  return actuation_verdict::accepted;
}

actuation_verdict plant_executive::accept(const scalar_actuation_t& a) {
  if (!fo_) {
    bad_command("bad command: scalar actuation for a machine plant");
    return actuation_verdict::out_of_range;
  }
  const std::int64_t j = a.answers_step;
  if (const auto v = check_order(j); v != actuation_verdict::accepted) return v;
  if (!std::isfinite(a.u)) {
    bad_command("bad command: non-finite actuation (NaN or Inf)");
    return actuation_verdict::non_finite;
  }
  held_command h;
  h.acts_on_step = j + delay_;
  h.u = a.enable ? a.u : 0.0;
  h.enabled = a.enable != 0;
  newest_accepted_ = j;
  slot_for(h.acts_on_step) = h;
  newest_ = h;
  ++counters_.accepted;
  return actuation_verdict::accepted;
}

void plant_executive::latch() {
  const std::int64_t k = step();
  if (latched_step_ == k) return;
  latched_step_ = k;
  held_command& h = slot_for(k);
  if (h.acts_on_step == k) {
    last_ = h;
  } else if (k >= delay_) {
    // Late: like a DSP whose interrupt overran, the newest command that has
    // arrived (meant for an earlier period) is loaded now; if none is newer
    // than the one in force, the inverter keeps the last command.
    ++counters_.late_commands;
    if (newest_.acts_on_step < k && newest_.acts_on_step > last_.acts_on_step) last_ = newest_;
  }
  h.acts_on_step = -1;
}

void plant_executive::advance() {
  latch();  // no-op when the period's command was latched at its start
  if (drive_) {
    drive_->step(last_.drive);
  } else {
    fo_->step(fo_faults_ ? 0.0 : last_.u);
  }
  update_faults();
}

void plant_executive::update_faults() {
  double speed = 0.0, peak = 0.0;
  if (drive_ && faults_.awaits_condition()) {
    speed = drive_->state()[sx::omega_m_rad_s];
    for (double i : drive_->phase_currents_a()) peak = std::max(peak, std::abs(i));
  }
  if (faults_.update(step(), speed, peak) > 0) hand_on_fault_effects();
}

void plant_executive::hand_on_fault_effects() {
  if (!drive_) return;  // the single-channel plant takes message faults only (on the link)
  sensors_->set_faults(faults_.sensors());
  drive_->set_open_phase(faults_.open_phase());
  drive_->set_dc_source_step(faults_.dc_source_step_v());
  drive_->set_load_torque_step(faults_.load_torque_step_nm());
}

void plant_executive::watchdog() {
  if (drive_) drive_->latch_fault(bus::kFaultWatchdog, "watchdog: controller silent");
  else fo_faults_ |= bus::kFaultWatchdog;
  last_ = held_command{};
  newest_ = held_command{};
}

void plant_executive::apply_scenario(const scenario_t& s) {
  if (s.seed != 0) run_seed_ = static_cast<std::uint64_t>(s.seed);
  if (s.reset) {
    ++counters_.experiments;
    if (drive_) {
      drive_->reset();
      sensors_->reseed(experiment_seed(run_seed_, static_cast<std::uint64_t>(counters_.experiments)));
    } else {
      fo_->reset();
      fo_faults_ = 0;
    }
    // The pipeline's step indices go on (lockstep rule 5): commands already in
    // flight act as they would on a real inverter, answers to steps before the
    // reset stay stale. Only the command held for a late period is forgotten.
    last_ = held_command{};
    newest_ = held_command{};
  }
  if (drive_) {
    if (s.load_resistance_ohm > 0 && std::isfinite(s.load_resistance_ohm))
      drive_->set_load_resistance(s.load_resistance_ohm);
    drive_->set_load_torque(s.load_torque_nm);
    drive_->set_rotor_locked(s.rotor_locked != 0);
    drive_->set_load_connected(s.load_connected != 0);
  }
  if (s.reset) faults_.reseed(experiment_seed(run_seed_, static_cast<std::uint64_t>(counters_.experiments)) ^ kLinkStream);
  // The scenario's faults replace those in force (none: cleared), armed from now.
  faults_.load(s, step(), config_.sample_time_s);
  hand_on_fault_effects();
  update_faults();
}

ground_truth_t describe_ground_truth(const plant_config& c, int converter_delay_steps, bool drive, double inertia_kgm2,
                                     double friction_nms) {
  ground_truth_t g{};
  g.preset = c.name;
  g.machine = to_string(c.machine);
  g.sample_time_s = c.sample_time_s;
  g.converter_delay_steps = converter_delay_steps;
  g.parameters_json = c.parameters_json;
  if (drive) {
    g.rs_ohm = c.motor.rs_ohm;
    g.ld_h = c.motor.ld_h;
    g.lq_h = c.motor.lq_h;
    g.flux_wb = c.motor.flux_wb;
    g.pole_pairs = c.motor.pole_pairs;
    g.inertia_kgm2 = inertia_kgm2;
    g.friction_nms = friction_nms;
    g.dc_link_v = c.inverter.dc_link_v;
    g.resolver_offset_rad = c.sensors.resolver_offset_rad;
  } else {
    g.k = c.first_order.k;
    g.p = c.first_order.p;
    g.dead_time_s = c.first_order.dead_time_s;
  }
  return g;
}

}  // namespace relayrig::plantsim
