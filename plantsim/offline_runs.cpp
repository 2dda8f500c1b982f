#include "plantsim/offline_runs.hpp"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "bus/codec.hpp"
#include "plantsim/first_order.hpp"
#include "plantsim/presets.hpp"
#include "plantsim/sensors.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/phase_sensors_t.hpp"

namespace relayrig::plantsim {

open_loop_result run_open_loop(const plant_config& c, double vd_v, double vq_v, double duration_s) {
  if (c.machine == machine_kind::first_order)
    throw preset_error(c.name + ": machine: expected a machine preset for open-loop dq voltages, got a first-order plant");
  plant_config cfg = c;
  cfg.load.connected_at_start = false;
  drive_plant plant(cfg);
  drive_command cmd;
  cmd.command = inverter_command::ideal_dq;
  cmd.vd_v = vd_v;
  cmd.vq_v = vq_v;
  const auto steps = static_cast<std::int64_t>(std::llround(duration_s / cfg.sample_time_s));
  for (std::int64_t k = 0; k < steps; ++k) plant.step(cmd);
  open_loop_result r;
  const auto& x = plant.state();
  r.speed_rad_s = x[sx::omega_m_rad_s];
  r.id_a = x[sx::id_a];
  r.iq_a = x[sx::iq_a];
  r.torque_nm = plant.outputs().torque_nm;
  r.time_s = plant.time_s();
  r.steps = steps;
  r.energy = plant.energy();
  return r;
}

nlohmann::json to_json(const open_loop_result& r) {
  const auto& e = r.energy;
  return {
      {"speed_rad_s", r.speed_rad_s},
      {"id_a", r.id_a},
      {"iq_a", r.iq_a},
      {"torque_nm", r.torque_nm},
      {"time_s", r.time_s},
      {"steps", r.steps},
      {"energy_in_j", e.terminal_in_j},
      {"copper_loss_j", e.stator_cu_j},
      {"friction_loss_j", e.friction_j},
      {"load_work_j", e.load_torque_work_j + e.armature_cu_j + e.load_resistor_j + e.shaft_damping_j},
      {"discrete_loss_j", e.discrete_loss_j},
      {"stored_energy_j", e.stored_j},
      {"stored_energy_change_j", e.stored_j - e.stored_initial_j},
      {"energy_residual_j", e.machine_residual_j},
  };
}

namespace {

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

double load_average() {
  std::ifstream in("/proc/loadavg");
  double l = -1;
  in >> l;
  return l;
}

double thread_cpu_ns() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e9 + static_cast<double>(ts.tv_nsec);
}

/// Per-period cost over `repeats` runs of `periods` periods: thread CPU time
/// (what the step costs; unaffected by preemption) and wall time (what a
/// loaded machine delivers), medians over the repeats.
template <class Body>
nlohmann::json time_periods(const std::string& name, const std::string& what, int periods, int repeats, Body body) {
  std::vector<double> cpu, wall;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_ns();
    for (int k = 0; k < periods; ++k) body(k);
    const double c1 = thread_cpu_ns();
    const auto t1 = std::chrono::steady_clock::now();
    cpu.push_back((c1 - c0) / periods);
    wall.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / periods);
  }
  std::sort(cpu.begin(), cpu.end());
  std::sort(wall.begin(), wall.end());
  return {{"name", name},
          {"what", what},
          {"cpu_ns_per_period_median", cpu[cpu.size() / 2]},
          {"cpu_ns_per_period_min", cpu.front()},
          {"wall_ns_per_period_median", wall[wall.size() / 2]},
          {"wall_ns_per_period_max", wall.back()},
          {"periods", periods},
          {"repeats", repeats}};
}

/// A rotating three-phase voltage (what a controller would command) cycled from
/// a table, so the bench times the plant and not the command's trigonometry.
struct rotating_commands {
  explicit rotating_commands(double amplitude_v) {
    for (int i = 0; i < 64; ++i) {
      const double th = 2.0 * std::numbers::pi * i / 64.0;
      cmds[i].command = inverter_command::pole_voltages;
      for (int k = 0; k < 3; ++k) cmds[i].pole_v[k] = amplitude_v * std::cos(th - k * 2.0 * std::numbers::pi / 3.0);
    }
  }
  const drive_command& at(int k) const { return cmds[k & 63]; }
  drive_command cmds[64];
};

}  // namespace

nlohmann::json run_bench(int periods, int repeats) {
  nlohmann::json results = nlohmann::json::array();
  const plant_config ema = load_preset("ema-pmsm-10pp");
  const plant_config dcl = load_preset("dc-load");
  const rotating_commands cmds(40.0);
  volatile double sink = 0;

  auto bench_drive = [&](const std::string& name, const std::string& what, plant_config c) {
    drive_plant plant(c);
    drive_sensors sensors(c.sensors, 1);
    results.push_back(time_periods(name, what, periods, repeats, [&](int k) {
      if (plant.tripped()) plant.reset();
      plant.step(cmds.at(k));
      sink = sink + sensors.sample(plant).phase_current_a[0];
    }));
  };

  plant_config pmsm_only = ema;
  bench_drive("pmsm+inverter+sensors", "ema-pmsm-10pp, pole voltages, stiff link, preset substeps", pmsm_only);

  plant_config full = ema;
  full.load = dcl.load;
  full.load.connected_at_start = true;
  full.protection.over_speed_rad_s = ema.protection.over_speed_rad_s;
  bench_drive("pmsm+dc-load+inverter+sensors",
              "ema-pmsm-10pp with dc-load's DC machine clutched (rigid), preset substeps (2: h = 40 us)", full);

  plant_config fine = full;
  fine.substeps = 4;
  bench_drive("pmsm+dc-load+inverter+sensors/4-substeps", "as above with 4 RK4 substeps (h = 20 us)", fine);

  plant_config heavy = dcl;
  heavy.load.coupling = coupling_kind::compliant;
  heavy.load.stiffness_nm_rad = 2000;
  heavy.load.damping_nms_rad = 0.5;
  heavy.inverter.dead_time_s = 1e-6;
  heavy.inverter.dc_link_capacitor = true;
  heavy.inverter.capacitance_f = 1e-3;
  heavy.inverter.source_resistance_ohm = 0.1;
  heavy.inverter.brake_on_v = 360;
  heavy.inverter.brake_off_v = 340;
  heavy.inverter.brake_resistance_ohm = 20;
  bench_drive("pmfsm+compliant-dc-load+dead-time+capacitor-link+sensors",
              "dc-load with harmonics, cogging, two-mass shaft, dead time, capacitor link, preset substeps", heavy);

  {
    first_order_plant fo(load_preset("seed1-first-order"));
    results.push_back(time_periods("first-order", "seed1-first-order, exact ZOH discretisation", periods, repeats,
                                   [&](int k) {
                                     fo.step((k & 64) ? 1.0 : -1.0);
                                     sink = sink + fo.output();
                                   }));
  }
  {
    phase_sensors_t s{};
    phase_actuation_t a{};
    a.command_kind = 1;
    std::array<std::uint8_t, 256> buf{};
    results.push_back(time_periods("encode-sensors+decode-actuation", "the real-time message work of one period",
                                   periods, repeats, [&](int k) {
                                     s.step = k;
                                     const int n = bus::encode(s, buf);
                                     a.answers_step = k;
                                     const int m = bus::encode(a, buf);
                                     phase_actuation_t back{};
                                     (void)bus::decode(buf.data(), static_cast<std::size_t>(m), back);
                                     sink = sink + n + back.answers_step;
                                   }));
  }
  return {{"machine", cpu_model()},
          {"cores", std::thread::hardware_concurrency()},
          {"load_average_1min", load_average()},
          {"goal_ns_per_period", 1000},
          {"sample_time_s", ema.sample_time_s},
          {"note", "wall-clock medians: other processes on the machine inflate them; see load_average_1min"},
          {"results", results}};
}

}  // namespace relayrig::plantsim
