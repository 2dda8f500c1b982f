#include "plantsim/cli.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cstdint>
#include <functional>
#include <ostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bus/contract.hpp"
#include "cli/bus_key_flag.hpp"
#include "cli/validators.hpp"
#include "plantsim/offline_runs.hpp"
#include "plantsim/presets.hpp"
#include "plantsim/run.hpp"
#include "realtime/thread_setup.hpp"

namespace relayrig::plantsim {
namespace {

using relayrig::cli::finite_number;
using relayrig::cli::non_negative_number;
using relayrig::cli::whole_number;

// A preset_error's text is already "<flag or field>: <what was expected>"
// ("--preset: expected one of ...", "--preset-file: x.json: rs_ohm: ..."): the
// same line, exit 2.
usage_error as_usage_error(const preset_error& e) {
  const std::string m = e.what();
  const auto colon = m.find(": ");
  if (colon == std::string::npos) return usage_error("--preset", m);
  return usage_error(m.substr(0, colon), m.substr(colon + 2));
}

// A subcommand's callback, with the presets' errors turned into usage errors.
std::function<void()> loading_presets(std::function<void()> body) {
  return [body = std::move(body)] {
    try {
      body();
    } catch (const preset_error& e) {
      throw as_usage_error(e);
    }
  };
}

struct preset_choice {
  std::string name, file;
  void add_to(CLI::App* app) {
    app->add_option("--preset", name, "shipped preset name (plantsim preset lists them)");
    app->add_option("--preset-file", file, "your own preset JSON file");
  }
  plant_config load() const {
    if (!name.empty() && !file.empty())
      throw usage_error("--preset", "expected either --preset or --preset-file, not both");
    if (name.empty() && file.empty()) throw usage_error("--preset", "expected a preset name or --preset-file FILE");
    return name.empty() ? load_preset_file(file) : load_preset(name);
  }
};

CLI::Validator rig_id() {
  return CLI::Validator(
      [](std::string& id) -> std::string {
        return bus::valid_rig_id(id) ? "" : bus::rig_id_expectation(id);
      },
      "RIG_ID");
}

}  // namespace

int run_cli(int argc, const char* const* argv, std::ostream& out, std::ostream& err, const std::atomic<bool>* stop) {
  CLI::App app{"plantsim: drive hardware simulator of the RelayRig HIL rig", "plantsim"};
  app.require_subcommand(1);

  auto* preset_cmd = app.add_subcommand("preset", "print a shipped preset as JSON");
  std::string preset_name;
  preset_cmd->add_option("name", preset_name, "preset name");
  preset_cmd->callback(loading_presets([&] {
    if (preset_name.empty())
      throw usage_error("NAME", fmt::format("expected a preset name, one of {}", fmt::join(preset_names(), " ")));
    (void)load_preset(preset_name);  // a shipped preset must itself be valid
    out << preset_json_in_file_order(preset_name).dump(2) << "\n";
  }));

  auto* ol = app.add_subcommand("open-loop", "constant dq voltages from rest; final state as JSON");
  preset_choice ol_preset;
  ol_preset.add_to(ol);
  double vd_v = 0, vq_v = 0, duration_s = 0;
  ol->add_option("--vd", vd_v, "d-axis voltage [V] (amplitude-invariant)")->required()->check(finite_number());
  ol->add_option("--vq", vq_v, "q-axis voltage [V]")->required()->check(finite_number());
  ol->add_option("--duration", duration_s, "simulated time [s]")
      ->required()
      ->check(finite_number("a duration in (0, 600] s", [](double t) { return t > 0 && t <= 600; }, "in (0, 600]"));
  ol->callback(loading_presets([&] {
    const plant_config c = ol_preset.load();
    if (c.machine == machine_kind::first_order)
      throw usage_error("--preset", "expected a machine preset (open-loop applies dq voltages); " + c.name +
                                        " is a first-order plant");
    out << to_json(run_open_loop(c, vd_v, vq_v, duration_s)).dump(2) << "\n";
  }));

  auto* bench = app.add_subcommand("bench", "CPU time of one control period per model configuration, as JSON");
  int periods = 200000, repeats = 7;
  bench->add_option("--periods", periods, "periods per repeat")
      ->check(whole_number(1000, 100000000))
      ->capture_default_str();
  bench->add_option("--repeats", repeats, "repeats (the median is reported)")
      ->check(whole_number(1, 1000))
      ->capture_default_str();
  bench->callback([&] { out << run_bench(periods, repeats).dump(2) << "\n"; });

  auto* run = app.add_subcommand("run", "the plant on the LCM bus, lockstep or realtime");
  preset_choice run_preset;
  run_preset.add_to(run);
  run_options o;
  o.lcm_url = bus::kDefaultLcmUrl;
  std::string mode;
  realtime_contract& k = o.contract;
  run->add_option("--rig-id", o.rig_id, "rig id (channel names RIG.<id>.*)")->required()->check(rig_id());
  run->add_option("--mode", mode, "lockstep or realtime")->required()->check(CLI::IsMember({"lockstep", "realtime"}));
  run->add_option("--lcm-url", o.lcm_url, "LCM provider URL")->capture_default_str();
  std::string bus_key;
  cli::add_bus_key_flag(run, bus_key);
  run->add_option("--steps", o.steps, "end after N steps and print a JSON summary")
      ->check(whole_number(1, INT64_MAX / 2));
  run->add_option("--seed", o.seed, "run seed of the sensor noise")
      ->check(whole_number(0, INT64_MAX))
      ->capture_default_str();
  run->add_option("--timeout-us", o.timeout_us, "lockstep: wait for an answer before re-publishing [us]")
      ->check(whole_number(10, 10000000))
      ->capture_default_str();
  run->add_option("--watchdog-timeouts", o.watchdog_timeouts, "lockstep: consecutive timeouts before the watchdog")
      ->check(whole_number(1, 1000000))
      ->capture_default_str();
  o.rt_priority = realtime::kPlantFifoPriority;
  o.rt_cpu = realtime::default_realtime_cpu();
  run->add_option("--rt-priority", o.rt_priority,
                  "realtime: ask for SCHED_FIFO at this priority (0 = do not; SCHED_OTHER where refused)")
      ->check(whole_number(0, 99))
      ->capture_default_str();
  run->add_flag("--mlockall", o.lock_memory, "realtime: lock the process's memory");
  run->add_option("--rt-cpu", o.rt_cpu,
                  "realtime: pin the real-time thread to this CPU (-1 = do not; default the last CPU, the controller's too)")
      ->check(whole_number(-1, 1023))
      ->capture_default_str();
  run->add_option("--rt-transport", o.rt_transport,
                  "realtime: the real-time channels on a socket of the loop's own (udp, on a udpm bus) or on liblcm")
      ->check(CLI::IsMember({"udp", "lcm"}))
      ->capture_default_str();
  run->add_option("--lockstep-transport", o.lockstep_transport,
                  "lockstep: sensors and actuation on a socket of the loop's own (udp, on a udpm bus; the controller "
                  "must use the same) or on liblcm")
      ->check(CLI::IsMember({"udp", "lcm"}))
      ->capture_default_str();
  run->add_option("--spin-us", o.spin_us, "realtime: spin this long before each deadline [us]")
      ->check(whole_number(0, 10000))
      ->capture_default_str();
  run->add_option("--rt-watchdog-s", o.rt_watchdog_s,
                  "realtime: trip the watchdog (inverter off) after this long without an answer [s]")
      ->check(finite_number("a time in [0.001, 60] s", [](double s) { return s >= 1e-3 && s <= 60.0; },
                           "in [0.001, 60]"))
      ->capture_default_str();
  run->add_option("--rt-allowance-s", k.allowance_s, "realtime contract: start-up time not judged [s]")
      ->check(non_negative_number())
      ->capture_default_str();
  run->add_option("--rt-lateness-p99-us", k.lateness_p99_us_max,
                  "realtime contract: largest p99 lateness of a period start [us]")
      ->check(non_negative_number())
      ->capture_default_str();
  run->add_option("--rt-missed-pct", k.missed_deadlines_pct_max,
                  "realtime contract: largest share of missed deadlines [%]")
      ->check(non_negative_number())
      ->capture_default_str();
  run->add_option("--rt-late-commands-pct", k.late_commands_pct_max,
                  "realtime contract: largest share of late commands [%]")
      ->check(non_negative_number())
      ->capture_default_str();
  run->add_option("--rt-overruns", k.consecutive_overruns_max, "realtime contract: longest run of consecutive overruns")
      ->check(whole_number(0, 1000000))
      ->capture_default_str();
  run->add_flag("--rt-halt", k.halt_on_overruns, "realtime: end the run at once when --rt-overruns is exceeded");
  int run_exit = cli::kSuccess;
  run->callback(loading_presets([&] {
    cli::use_bus_key_flag(bus_key);
    o.config = run_preset.load();
    o.realtime = mode == "realtime";
    o.stop = stop;
    run_exit = run_plant(o, out);
  }));

  const int code = cli::run(app, argc, argv, out, err);
  return code != cli::kSuccess ? code : run_exit;
}

}  // namespace relayrig::plantsim
