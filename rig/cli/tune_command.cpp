#include "rig/cli/commands.hpp"

#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <fmt/core.h>
#include <spdlog/spdlog.h>

#include "bus/auth.hpp"
#include "bus/contract.hpp"
#include "cli/bus_key_flag.hpp"
#include "rig/campaign.hpp"
#include "rig/campaign_json.hpp"
#include "rig/cascade.hpp"
#include "rig/in_process_rig.hpp"
#include "rig/local_rig.hpp"
#include "rig/cli/recording_flags.hpp"
#include "store/run_store.hpp"

namespace relayrig::rig::cli {
namespace {

using json = nlohmann::json;

struct tune_flags {
  std::string rig_id;
  std::string lcm_url = bus::kDefaultLcmUrl;
  std::string store_path;
  std::string request_file;
  std::string loop = "scalar";
  std::vector<int> delays;
  std::vector<double> margins;
  std::optional<double> relay_amplitude;
  std::optional<double> filter_tc_s;
  std::string estimator = "fourier";
  bool no_validate = false;
  std::optional<double> step_amplitude;
  std::optional<int> record_samples;
  bool spawn_local = false;
  bool in_process = false;
  int rigs = 1;
  std::string preset;
  recording_options record;
  std::string resume;          // --resume RUN: an interrupted campaign of --store to continue
  int kill_after_results = 0;  // hidden: SIGKILL this process after the n-th committed point (tests of the store)
  // The flags that shape a request: a resumed run's request is the stored one.
  std::vector<std::pair<std::string, const CLI::Option*>> request_flags;
};

bool flag_set(const std::vector<int>& v) { return !v.empty(); }
bool flag_set(const std::vector<double>& v) { return !v.empty(); }
template <class T> bool flag_set(const std::optional<T>& v) { return v.has_value(); }

// Flags become the same JSON request the web server accepts, so that one
// validation serves both.
json request_from_flags(const tune_flags& f) {
  json j;
  if (!f.request_file.empty()) {
    std::ifstream in(f.request_file);
    if (!in) throw std::invalid_argument("--request: cannot read '" + f.request_file + "'");
    j = json::parse(in, nullptr, false);
    if (j.is_discarded()) throw std::invalid_argument("--request: '" + f.request_file + "' is not valid JSON");
  } else {
    j = json::object();
  }
  if (!f.rig_id.empty()) j["rig_id"] = f.rig_id;
  if (!f.preset.empty()) j["preset"] = f.preset;
  if (f.loop != "scalar" || !j.contains("loop")) j["loop"] = f.loop;
  if (j.value("loop", std::string()) == "cascade") {
    // A cascade's grids are per stage: a flag would not say which.
    const std::pair<const char*, bool> per_stage[] = {
        {"--delays", flag_set(f.delays)},           {"--phase-margins", flag_set(f.margins)},
        {"--relay-amplitude", flag_set(f.relay_amplitude)}, {"--filter-tc", flag_set(f.filter_tc_s)},
        {"--step-amplitude", flag_set(f.step_amplitude)},   {"--record-samples", flag_set(f.record_samples)}};
    for (const auto& [flag, set] : per_stage)
      if (set)
        throw std::invalid_argument(std::string(flag) + ": a cascade sets it per stage in the request file "
                                    "(\"current\": {...}, \"speed\": {...}), not by a flag");
    if (f.estimator != "fourier") j["estimator"] = f.estimator;
    if (f.no_validate) j["validate"] = false;
    return j;
  }
  if (!f.delays.empty()) j["delays_samples"] = f.delays;
  if (!f.margins.empty()) j["phase_margins_deg"] = f.margins;
  if (f.relay_amplitude) j["relay_amplitude"] = *f.relay_amplitude;
  if (f.filter_tc_s) j["filter_tc_s"] = *f.filter_tc_s;
  if (!j.contains("estimator")) j["estimator"] = f.estimator;
  if (f.no_validate) j["validate"] = false;
  if (f.step_amplitude) j["step_amplitude"] = *f.step_amplitude;
  if (f.record_samples) j["record_samples"] = *f.record_samples;
  return j;
}

// The request's status as an exit: a request that does not fit the plant is bad
// input (exit 2, the field named); a stop by SIGINT/SIGTERM exits 130 once the
// rig is de-energised.
void exit_for(const std::string& status, const std::string& error) {
  if (status == "refused") throw CLI::ValidationError(error);
  if (status == "stopped") throw CLI::RuntimeError(130);
  if (status == "failed") throw std::runtime_error("campaign failed: " + error);
}

void print(json j) {
  // With --bus-key: the records (and anything else) the bus key refused, by kind (docs/security.md).
  if (bus::process_bus_key()) j["bus_auth"] = {{"refused", json::parse(bus::auth_refusals_json(bus::process_auth_refusals()))}};
  std::printf("%s\n", j.dump(2).c_str());
  std::fflush(stdout);
}

// `rig tune --resume RUN --store F`: the stored run's request, on the rig the
// flags name (--rig-id, or a local rig of its preset; by default the rig it ran
// on). A run that is a stage or a preparation step of a cascade resumes the
// whole cascade (its request kept in the store's `cascades`).
struct resumed_run {
  std::unique_ptr<store::run_store> store;
  campaign_resume single;            // a single-loop campaign's run
  std::string cascade_id;            // or a cascade's
  cascade_resume cascade;
  json request;
};

resumed_run open_resumed_run(const tune_flags& f) {
  if (f.store_path.empty())
    throw CLI::ValidationError("--resume: continues a run of a store: expected --store F with it");
  for (const auto& [name, option] : f.request_flags)
    if (option->count() > 0) {
      std::string given;
      for (const auto& v : option->results()) given += (given.empty() ? "" : ",") + v;
      throw CLI::ValidationError("--resume: the run continues with its own request: expected no " + name + ", got " +
                                 name + " " + given);
    }
  if (f.rigs != 1)
    throw CLI::ValidationError("--resume: continues one rig's run: expected no --rigs, got --rigs " + std::to_string(f.rigs));
  const auto id = store::parse_run_id(f.resume);
  if (!id) throw CLI::ValidationError("--resume: expected a run id (a positive integer), got '" + f.resume + "'");
  resumed_run r;
  r.store = std::make_unique<store::run_store>(f.store_path);  // marks the runs of dead owners interrupted
  const auto details = r.store->run_details(*id);
  if (!details) throw CLI::ValidationError("--resume: no run " + f.resume + " in " + f.store_path);
  // A run that a live process still owns, or one that finished, is not continued.
  auto refuse_unless_resumable = [&](const std::string& what, const std::string& status) {
    if (status != "interrupted" && status != "stopped" && status != "failed")
      throw CLI::ValidationError("--resume: " + what + " is " + status +
                                 ": expected an interrupted, stopped or failed one to continue (" + f.store_path + ")");
  };
  r.cascade_id = cascade_of_campaign(*r.store, details->at("run").at("campaign_id").get<std::string>());
  if (r.cascade_id.empty()) {
    refuse_unless_resumable("run " + f.resume, details->at("run").at("status").get<std::string>());
    r.single = campaign_resume::from_store(*r.store, *id);
    r.request = details->at("request");
  } else {
    // A killed cascade's own row stays "running": whether it lives is its runs' (their owners).
    const auto cascade = *r.store->find_cascade(r.cascade_id);
    if (cascade.status != "running")
      refuse_unless_resumable("run " + f.resume + "'s cascade " + r.cascade_id, cascade.status);
    for (const char* kind : {"-prep", "-"})
      for (int k = 1;; ++k) {
        const std::int64_t run = r.store->run_of_campaign(r.cascade_id + kind + std::to_string(k));
        if (!run) break;
        if ((*r.store->run_details(run))["run"]["status"] == "running")
          throw CLI::ValidationError("--resume: run " + std::to_string(run) + " of cascade " + r.cascade_id +
                                     " is running: expected an interrupted, stopped or failed one to continue (" +
                                     f.store_path + ")");
        if (std::string(kind) == "-") r.cascade.stages.emplace(k, campaign_resume::from_store(*r.store, run));
      }
    r.request = cascade.request;
  }
  if (!r.request.is_object())
    throw CLI::ValidationError("--resume: run " + f.resume + " has no stored request to continue");
  if (f.spawn_local || f.in_process) r.request.erase("rig_id");  // the local rig's own id, below
  if (!f.rig_id.empty()) r.request["rig_id"] = f.rig_id;
  return r;
}

void run_tune(const tune_flags& f, const std::atomic<bool>& stop) {
  json j;
  std::string preset;
  std::optional<resumed_run> resumed;
  if (!f.resume.empty()) resumed.emplace(open_resumed_run(f));
  const bool cascade = [&] {
    try {
      j = resumed ? resumed->request : request_from_flags(f);
    } catch (const std::invalid_argument& e) {
      throw CLI::ValidationError(e.what());
    }
    return j.value("loop", std::string()) == "cascade";
  }();
  // Local rigs: processes on the bus (--spawn-local) or simulated here (--in-process).
  const bool local_rigs = f.spawn_local || f.in_process;
  const char* local_flag = f.in_process ? "--in-process" : "--spawn-local";
  if (local_rigs) {
    if (!f.rig_id.empty() || j.contains("rig_id"))
      throw CLI::ValidationError(std::string(local_flag) + ": runs a rig of its own: expected no --rig-id and no "
                                 "\"rig_id\" in the request, got '" + j.value("rig_id", f.rig_id) + "'");
    if (!j.contains("preset"))
      throw CLI::ValidationError(std::string(local_flag) + ": needs the plantsim preset to run: expected --preset NAME "
                                 "or \"preset\" in the request, got none");
    j["rig_id"] = "local";  // validated with a stand-in; the local rig's id replaces it
  }
  // Everything is validated before anything starts or moves.
  std::optional<campaign_request> single;
  std::optional<cascade_request> stages;
  try {
    if (cascade) stages = cascade_request::from_json(j);
    else single = campaign_request::from_json(j);
  } catch (const std::invalid_argument& e) {
    throw CLI::ValidationError(e.what());
  }
  if (f.record.enabled()) {
    try {
      f.record.check();
    } catch (const std::invalid_argument& e) {
      throw CLI::ValidationError(e.what());
    }
    if (f.in_process)
      throw CLI::ValidationError("--record-log: records the bus's traffic, and an --in-process rig has no bus: expected "
                                 "--spawn-local or --rig-id with it");
  }
  if (f.rigs != 1 && !local_rigs)
    throw CLI::ValidationError("--rigs: spreads the delays over local rigs: expected with --spawn-local or "
                               "--in-process, got --rigs " + std::to_string(f.rigs) + " without either");
  // Stopped and reaped on every way out (rig/local_rig.hpp).
  std::vector<std::unique_ptr<local_rig>> local;
  std::vector<std::string> rig_ids;
  rig_endpoint at(f.lcm_url);
  if (f.in_process) {
    // No process and no bus: plant and firmware stepped by the campaign's thread.
    auto rigs = std::make_shared<in_process_rigs>();
    plantsim::plant_config plant;
    try {
      plant = in_process_preset(j.at("preset").get<std::string>());
    } catch (const std::invalid_argument& e) {
      throw CLI::ValidationError(e.what());  // nothing started
    }
    for (int n = 0; n < f.rigs; ++n) rig_ids.push_back(rigs->add("in-process-" + std::to_string(n), plant).rig_id());
    at = rig_endpoint(std::move(rigs));
  } else if (f.spawn_local) {
    for (int n = 0; n < f.rigs; ++n) {
      local_rig_options o;
      o.preset = j.at("preset").get<std::string>();
      o.lcm_url = f.lcm_url;
      o.rig_id = unique_local_rig_id(n);
      try {
        local.push_back(std::make_unique<local_rig>(o));
      } catch (const std::invalid_argument& e) {
        throw CLI::ValidationError(e.what());  // no such preset: bad input, nothing started
      }
      spdlog::info("started a local rig '{}' ({})", local.back()->rig_id(), o.preset);
      rig_ids.push_back(local.back()->rig_id());
    }
  }
  if (local_rigs) {
    if (single) single->rig_id = rig_ids.front();
    if (stages) {
      stages->rig_id = stages->current.rig_id = rig_ids.front();
      for (auto& s : stages->speed) s.request.rig_id = rig_ids.front();
    }
  }
  std::unique_ptr<store::run_store> store;
  if (resumed) store = std::move(resumed->store);
  else if (!f.store_path.empty()) store = std::make_unique<store::run_store>(f.store_path);
  // The recording listens before the campaign's first message (rig/recording.hpp).
  std::optional<run_recording> recording;
  try {
    recording.emplace(f.record, "tune", f.lcm_url,
                      rig_ids.empty() ? std::vector<std::string>{single ? single->rig_id : stages->rig_id} : rig_ids);
  } catch (const std::invalid_argument& e) {
    throw CLI::ValidationError(e.what());
  }
  campaign_observer obs;
  obs.on_event = [](const std::string& kind, int point, const json& payload) {
    spdlog::info("{}{} {}", kind, point >= 0 ? fmt::format(" #{}", point) : "", payload.dump().substr(0, 160));
  };
  if (f.kill_after_results > 0)
    obs.point_committed = [n = f.kill_after_results, commits = 0](std::int64_t, int) mutable {
      if (++commits == n) ::raise(SIGKILL);  // a deterministic kill point: right after the n-th commit
    };
  if (stages) {
    // Kept under its id, so that --resume can continue it (its stages are the campaigns "<id>-<k>").
    const std::string cascade_id = resumed ? resumed->cascade_id : new_campaign_id();
    if (store && !resumed) store->add_cascade(cascade_id, j);
    // A resumed cascade is running again; refused (another plant, nothing moved), it is left as it was, to resume.
    const std::string status_before = store && resumed ? store->find_cascade(cascade_id)->status : "";
    if (store && resumed) store->finish_cascade(cascade_id, "running");
    const cascade_outcome out =
        run_cascade(*stages, at, store.get(), obs, stop, rig_ids, cascade_id, resumed ? &resumed->cascade : nullptr);
    if (store) store->finish_cascade(cascade_id, resumed && out.status == "refused" ? status_before : out.status);
    const json recorded = recording->finish();
    local.clear();  // the local rig's processes end here, reaped, before the report
    json printed = cascade_output_json(*stages, out);
    if (!recorded.is_null()) printed["recording"] = recorded;
    if (resumed) {
      int replayed = 0;
      for (const auto& stage : out.stages) replayed += stage.outcome.tests_replayed;
      printed["resumed"] = {{"cascade_id", cascade_id}, {"tests_replayed", replayed}};
    }
    print(printed);
    exit_for(out.status, out.error);
    return;
  }
  const auto t0 = std::chrono::steady_clock::now();
  const campaign_outcome out = resumed ? run_campaign(*single, at, store.get(), obs, stop, {}, &resumed->single)
                                       : run_campaign_on_rigs(*single, rig_ids, at, store.get(), obs, stop);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const json recorded = recording->finish();
  local.clear();
  // A single loop's design is chosen by the default rule where its steps were
  // measured, or is the one its delay search found.
  json printed = campaign_output_json(*single, out, single_loop_rule(*single), wall_s);
  if (!recorded.is_null()) printed["recording"] = recorded;
  if (resumed) printed["resumed"] = {{"run_id", out.run_id}, {"tests_replayed", out.tests_replayed}};
  print(printed);
  exit_for(out.status, out.error);
}

}  // namespace

void add_tune_command(CLI::App& app, const std::atomic<bool>& stop) {
  auto flags = std::make_shared<tune_flags>();
  auto* tune = app.add_subcommand("tune", "Run a relay tuning campaign on a rig over the bus and print the result as JSON");
  tune->add_option("--rig-id", flags->rig_id, "rig to tune (channels RIG.<id>.*)");
  tune->add_option("--lcm-url", flags->lcm_url, "LCM provider URL")->capture_default_str();
  tune->add_option("--store", flags->store_path, "SQLite file to keep the run in");
  tune->add_option("--request", flags->request_file, "campaign request as a JSON file (flags override it)");
  tune->add_option("--loop", flags->loop, "loop to tune")->check(CLI::IsMember({"scalar", "current_d", "current_q", "speed", "cascade"}));
  tune->add_option("--delays", flags->delays, "inserted delays in whole samples, e.g. --delays 1,3,5")->delimiter(',');
  tune->add_option("--phase-margins", flags->margins, "phase margins [deg], e.g. --phase-margins 60,45")->delimiter(',');
  tune->add_option("--relay-amplitude", flags->relay_amplitude, "relay output U (plant-input unit)");
  tune->add_option("--filter-tc", flags->filter_tc_s, "relay filter T_f [s] (default T_s/0.3)");
  tune->add_option("--estimator", flags->estimator, "Nyquist-point estimator for the design")->check(CLI::IsMember({"fourier", "df"}));
  tune->add_flag("--no-validate", flags->no_validate, "skip the step test of each design");
  tune->add_option("--step-amplitude", flags->step_amplitude, "validation step size (loop-output unit)");
  tune->add_option("--record-samples", flags->record_samples, "relay test record length [samples]");
  tune->add_flag("--spawn-local", flags->spawn_local,
                 "start plantsim (the request's \"preset\") and rig ctrl here under a fresh rig id, and stop them after");
  tune->add_flag("--in-process", flags->in_process,
                 "simulate the request's \"preset\" and the emulated firmware in this process, without the bus "
                 "(the same plant and firmware code, lockstep as fast as a core steps it: for sweeps)");
  tune->add_option("--rigs", flags->rigs,
                   "with --spawn-local or --in-process: N local rigs, each stage's delays spread over them")
      ->check(CLI::Range(1, 8))
      ->capture_default_str();
  tune->add_option("--preset", flags->preset, "plantsim preset the request is for (with --spawn-local: the one started)");
  add_recording_flags(tune, flags->record);
  tune->add_option("--resume", flags->resume,
                   "continue the interrupted (or stopped) run RUN of --store with its own request: tests it stored are "
                   "analysed from their records, the rest run on the rig (--rig-id, --spawn-local or --in-process; "
                   "by default the rig it ran on)");
  tune->add_option("--kill-after-results", flags->kill_after_results, "")->group("")->check(CLI::Range(1, 100000));
  for (const char* name : {"--request", "--loop", "--delays", "--phase-margins", "--relay-amplitude", "--filter-tc",
                           "--estimator", "--no-validate", "--step-amplitude", "--record-samples", "--preset"})
    flags->request_flags.emplace_back(name, tune->get_option(name));
  auto bus_key = std::make_shared<std::string>();
  relayrig::cli::add_bus_key_flag(tune, *bus_key);
  tune->callback([flags, bus_key, &stop] {
    relayrig::cli::use_bus_key_flag(*bus_key);
    run_tune(*flags, stop);
  });
}

}  // namespace relayrig::rig::cli
