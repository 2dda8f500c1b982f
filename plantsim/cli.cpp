#include "plantsim/cli.hpp"

#include <cmath>
#include <iostream>
#include <optional>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bus/contract.hpp"
#include "plantsim/offline_runs.hpp"
#include "plantsim/presets.hpp"
#include "plantsim/run.hpp"

namespace relayrig::plantsim {

double parse_finite(const std::string& flag, const std::string& text) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    throw usage_error(flag, "a finite number, got \"" + text + "\"");
  }
  if (used != text.size() || !std::isfinite(v)) throw usage_error(flag, "a finite number, got \"" + text + "\"");
  return v;
}

namespace {

std::int64_t parse_integer(const std::string& flag, const std::string& text, std::int64_t lo, std::int64_t hi) {
  std::size_t used = 0;
  long long v = 0;
  const std::string expected = "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  try {
    v = std::stoll(text, &used);
  } catch (const std::exception&) {
    throw usage_error(flag, expected + ", got \"" + text + "\"");
  }
  if (used != text.size() || v < lo || v > hi) throw usage_error(flag, expected + ", got \"" + text + "\"");
  return v;
}

struct preset_choice {
  std::string name, file;
  void add_to(CLI::App* app) {
    app->add_option("--preset", name, "shipped preset name (plantsim preset lists them)");
    app->add_option("--preset-file", file, "your own preset JSON file");
  }
  plant_config load() const {
    if (!name.empty() && !file.empty()) throw usage_error("--preset", "either --preset or --preset-file, not both");
    if (name.empty() && file.empty()) throw usage_error("--preset", "a preset name or --preset-file FILE");
    return name.empty() ? load_preset_file(file) : load_preset(name);
  }
};

std::string require(const std::string& flag, const std::string& value, const std::string& expected) {
  if (value.empty()) throw usage_error(flag, expected + " (the flag is required)");
  return value;
}

}  // namespace

int run_cli(int argc, const char* const* argv, std::ostream& out, std::ostream& err, const std::atomic<bool>* stop) {
  CLI::App app{"plantsim: drive hardware simulator of the RelayRig HIL rig"};
  app.require_subcommand(1);

  auto* preset_cmd = app.add_subcommand("preset", "print a shipped preset as JSON");
  std::string preset_name;
  preset_cmd->add_option("name", preset_name, "preset name");

  auto* ol = app.add_subcommand("open-loop", "constant dq voltages from rest; final state as JSON");
  preset_choice ol_preset;
  ol_preset.add_to(ol);
  std::string vd_text, vq_text, duration_text;
  ol->add_option("--vd", vd_text, "d-axis voltage [V] (amplitude-invariant)");
  ol->add_option("--vq", vq_text, "q-axis voltage [V]");
  ol->add_option("--duration", duration_text, "simulated time [s]");

  auto* bench = app.add_subcommand("bench", "CPU time of one control period per model configuration, as JSON");
  std::string periods_text = "200000", repeats_text = "7";
  bench->add_option("--periods", periods_text, "periods per repeat");
  bench->add_option("--repeats", repeats_text, "repeats (the median is reported)");

  auto* run = app.add_subcommand("run", "the plant on the LCM bus, lockstep or realtime");
  preset_choice run_preset;
  run_preset.add_to(run);
  std::string rig_id, mode, lcm_url = bus::kDefaultLcmUrl, steps_text, seed_text = "1", timeout_text = "20000",
                           watchdog_text = "25", prio_text = "0", spin_text = "50";
  bool mlock = false;
  run->add_option("--rig-id", rig_id, "rig id (channel names RIG.<id>.*)");
  run->add_option("--mode", mode, "lockstep or realtime");
  run->add_option("--lcm-url", lcm_url, "LCM provider URL");
  run->add_option("--steps", steps_text, "end after N steps and print a JSON summary");
  run->add_option("--seed", seed_text, "run seed of the sensor noise");
  run->add_option("--timeout-us", timeout_text, "lockstep: wait for an answer before re-publishing [us]");
  run->add_option("--watchdog-timeouts", watchdog_text, "lockstep: consecutive timeouts before the watchdog");
  run->add_option("--rt-priority", prio_text, "realtime: ask for SCHED_FIFO at this priority (1-99)");
  run->add_flag("--mlockall", mlock, "realtime: lock the process's memory");
  run->add_option("--spin-us", spin_text, "realtime: spin this long before each deadline [us]");
  std::string allowance_text = "0.2", lateness_text = "20", missed_text = "0.1", late_text = "1", overruns_text = "10";
  bool halt_on_overruns = false;
  run->add_option("--rt-allowance-s", allowance_text, "realtime contract: start-up time not judged [s]");
  run->add_option("--rt-lateness-p99-us", lateness_text, "realtime contract: largest p99 lateness of a period start [us]");
  run->add_option("--rt-missed-pct", missed_text, "realtime contract: largest share of missed deadlines [%]");
  run->add_option("--rt-late-commands-pct", late_text, "realtime contract: largest share of late commands [%]");
  run->add_option("--rt-overruns", overruns_text, "realtime contract: longest run of consecutive overruns");
  run->add_flag("--rt-halt", halt_on_overruns, "realtime: end the run at once when --rt-overruns is exceeded");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    out << app.help();
    return 0;
  } catch (const CLI::CallForAllHelp& e) {
    out << app.help();
    return 0;
  } catch (const CLI::ParseError& e) {
    err << "error: " << e.what() << "\n";
    return 2;
  }

  try {
    if (*preset_cmd) {
      if (preset_name.empty()) {
        std::string names;
        for (const auto& n : preset_names()) names += " " + n;
        throw usage_error("NAME", "a preset name, one of" + names);
      }
      (void)load_preset(preset_name);  // a shipped preset must itself be valid
      out << preset_json_in_file_order(preset_name).dump(2) << "\n";
      return 0;
    }
    if (*ol) {
      const plant_config c = ol_preset.load();
      const double vd = parse_finite("--vd", require("--vd", vd_text, "a d-axis voltage in V"));
      const double vq = parse_finite("--vq", require("--vq", vq_text, "a q-axis voltage in V"));
      const double duration = parse_finite("--duration", require("--duration", duration_text, "a duration in s"));
      if (!(duration > 0) || duration > 600) throw usage_error("--duration", "a duration in (0, 600] s");
      if (c.machine == machine_kind::first_order)
        throw usage_error("--preset", "a machine preset (open-loop applies dq voltages); " + c.name +
                                          " is a first-order plant");
      out << to_json(run_open_loop(c, vd, vq, duration)).dump(2) << "\n";
      return 0;
    }
    if (*bench) {
      const int periods = static_cast<int>(parse_integer("--periods", periods_text, 1000, 100000000));
      const int repeats = static_cast<int>(parse_integer("--repeats", repeats_text, 1, 1000));
      out << run_bench(periods, repeats).dump(2) << "\n";
      return 0;
    }
    if (*run) {
      run_options o;
      o.config = run_preset.load();
      o.rig_id = require("--rig-id", rig_id, "a rig id of 1-32 characters [A-Za-z0-9_-]");
      if (!bus::valid_rig_id(o.rig_id))
        throw usage_error("--rig-id", "1-32 characters of [A-Za-z0-9_-], got \"" + o.rig_id + "\"");
      require("--mode", mode, "lockstep or realtime");
      if (mode != "lockstep" && mode != "realtime")
        throw usage_error("--mode", "lockstep or realtime, got \"" + mode + "\"");
      o.realtime = mode == "realtime";
      o.lcm_url = lcm_url;
      if (!steps_text.empty()) o.steps = parse_integer("--steps", steps_text, 1, INT64_MAX / 2);
      o.seed = static_cast<std::uint64_t>(parse_integer("--seed", seed_text, 0, INT64_MAX));
      o.timeout_us = static_cast<int>(parse_integer("--timeout-us", timeout_text, 10, 10000000));
      o.watchdog_timeouts = static_cast<int>(parse_integer("--watchdog-timeouts", watchdog_text, 1, 1000000));
      o.rt_priority = static_cast<int>(parse_integer("--rt-priority", prio_text, 0, 99));
      o.lock_memory = mlock;
      o.spin_us = static_cast<int>(parse_integer("--spin-us", spin_text, 0, 10000));
      o.contract.allowance_s = parse_finite("--rt-allowance-s", allowance_text);
      o.contract.lateness_p99_us_max = parse_finite("--rt-lateness-p99-us", lateness_text);
      o.contract.missed_deadlines_pct_max = parse_finite("--rt-missed-pct", missed_text);
      o.contract.late_commands_pct_max = parse_finite("--rt-late-commands-pct", late_text);
      if (o.contract.allowance_s < 0) throw usage_error("--rt-allowance-s", "a time >= 0, got \"" + allowance_text + "\"");
      o.contract.consecutive_overruns_max = static_cast<int>(parse_integer("--rt-overruns", overruns_text, 0, 1000000));
      o.contract.halt_on_overruns = halt_on_overruns;
      o.stop = stop;
      return run_plant(o, out, err);
    }
  } catch (const usage_error& e) {
    err << "error: " << e.what() << "\n";
    return 2;
  } catch (const preset_error& e) {
    err << "error: " << e.what() << "\n";
    return 2;
  }
  return 2;
}

}  // namespace relayrig::plantsim
