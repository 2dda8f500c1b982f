// rig accept: an acceptance suite on one or more rigs, for a firmware team's CI
// (docs/accept.md): exit 0 when every case passes, 1 when any fails or could
// not run, 2 for a bad suite or flags, 130 when stopped by a signal; JUnit XML
// for the CI server, the --json report on stdout, a summary on stderr, and
// every case result kept in the store for `rig history`.
// rig history: a suite's results per firmware id, and what regressed.
#include <unistd.h>

#include <csignal>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <memory>
#include <set>
#include <fmt/core.h>
#include <fmt/ranges.h>

#include "bus/contract.hpp"
#include "cli/bus_key_flag.hpp"
#include "cli/entry.hpp"
#include "firmware/firmware_id.hpp"
#include "rig/accept/history.hpp"
#include "rig/accept/junit.hpp"
#include "rig/accept/runner.hpp"
#include "rig/accept/suite.hpp"
#include "rig/cli/commands.hpp"
#include "rig/cli/recording_flags.hpp"
#include "rig/in_process_rig.hpp"
#include "rig/local_rig.hpp"
#include "store/run_store.hpp"

namespace relayrig::rig::cli {
namespace {

using json = nlohmann::json;
using relayrig::cli::usage_error;

struct accept_flags {
  std::string suite_path;
  bool spawn_local = false;
  bool in_process = false;
  int local_rigs = 1;
  std::string local_defect;
  std::string rig_id;
  std::vector<std::string> rigs;
  std::string shard;
  std::string junit_path;
  bool json = false;
  std::string store_path;
  std::string firmware_id;
  std::string lcm_url = bus::kDefaultLcmUrl;
  recording_options record;
  std::string resume;          // --resume ID: an acceptance run of --store to continue
  int kill_after_results = 0;  // hidden: SIGKILL this process after the n-th committed result (tests of the store)
};

struct shard_spec {
  int index = 1, count = 1;
};

shard_spec parse_shard(const std::string& text) {
  shard_spec s;
  if (text.empty()) return s;
  const auto slash = text.find('/');
  auto whole = [](const std::string& t, int& out) {
    if (t.empty() || t.size() > 6 || t.find_first_not_of("0123456789") != std::string::npos) return false;
    out = std::stoi(t);
    return true;
  };
  if (slash == std::string::npos || !whole(text.substr(0, slash), s.index) || !whole(text.substr(slash + 1), s.count) ||
      s.count < 1 || s.index < 1 || s.index > s.count)
    throw usage_error("--shard", "expected I/N with 1 <= I <= N (1-based: the cases whose index modulo N is I - 1), got '" +
                                     text + "'");
  return s;
}

std::string host_name() {
  char buf[256] = {};
  gethostname(buf, sizeof buf - 1);
  return buf;
}

// One line per case on stderr, as the case ends: "PASS d-step  overshoot 4.1 %, ...".
std::string case_line(const accept::case_result& c) {
  const auto& m = c.measured;
  auto f = [](const std::optional<double>& x, const char* unit) {
    return x ? fmt::format("{:.4g}{}", *x, unit) : std::string("-");
  };
  std::string figures = c.status == "error" ? std::string()
                        : m.trip != accept::trip_kind::none
                            ? fmt::format("trip {} at {}", accept::trip_name(m.trip), f(m.trip_time_s, " s"))
                            : fmt::format("overshoot {}, settling {}, steady error {}", f(m.overshoot_pct, " %"),
                                          f(m.settling_time_s, " s"), f(m.steady_error, ""));
  const char* tag = c.status == "passed" ? "PASS " : c.status == "failed" ? "FAIL " : "ERROR";
  return fmt::format("  {} {:<28} {}{}  [{} {:.2f} s]", tag, c.name, figures,
                     c.reason.empty() ? "" : (figures.empty() ? "" : " -- ") + c.reason, c.rig_id, c.duration_s);
}

void run_accept(const accept_flags& f, const std::atomic<bool>& stop) {
  accept::suite suite;
  try {
    suite = accept::load_suite(f.suite_path);
  } catch (const std::invalid_argument& e) {
    // "<file>: <json path>: expected ..., got ...": exit 2.
    const std::string what = e.what();
    const auto colon = what.find(": ");
    throw usage_error(what.substr(0, colon), what.substr(colon + 2));
  }
  const shard_spec shard = parse_shard(f.shard);
  std::vector<std::string> rigs;
  if (!f.rig_id.empty()) rigs.push_back(f.rig_id);
  for (const auto& r : f.rigs)
    if (std::find(rigs.begin(), rigs.end(), r) == rigs.end()) rigs.push_back(r);
  // Local rigs: processes on the bus (--spawn-local) or simulated here (--in-process).
  const bool local_rigs = f.spawn_local || f.in_process;
  const std::string local_flag = f.in_process ? "--in-process" : "--spawn-local";
  if (local_rigs && !rigs.empty())
    throw usage_error(local_flag, "expected either " + local_flag + " or --rig-id/--rigs, got both");
  if (!local_rigs && rigs.empty())
    throw usage_error("--rig-id",
                      "expected a rig to run on: --rig-id ID, --rigs A,B,..., --spawn-local or --in-process");
  for (const auto& r : rigs)
    if (!bus::valid_rig_id(r)) throw usage_error(f.rig_id == r ? "--rig-id" : "--rigs", bus::rig_id_expectation(r));
  if (!local_rigs && (f.local_rigs != 1 || !f.local_defect.empty()))
    throw usage_error(f.local_rigs != 1 ? "--local-rigs" : "--local-defect",
                      "expected with --spawn-local or --in-process only");
  if (!f.local_defect.empty()) {
    try {
      firmware::firmware_defect_of(f.local_defect);
    } catch (const std::invalid_argument& e) {
      throw usage_error("--local-defect", e.what());
    }
  }
  if (f.record.enabled()) {
    try {
      f.record.check();
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      throw usage_error(what.substr(0, what.find(": ")), what.substr(what.find(": ") + 2));
    }
    if (f.in_process)
      throw usage_error("--record-log", "records the bus's traffic, and an --in-process rig has no bus: expected "
                                        "--spawn-local, --rig-id or --rigs with it");
  }
  if (f.firmware_id.size() > 64) throw usage_error("--firmware-id", "expected at most 64 characters, got '" + f.firmware_id + "'");

  // The store is opened first: --resume reads what its run committed before anything starts.
  std::unique_ptr<store::run_store> store;
  if (!f.store_path.empty()) store = std::make_unique<store::run_store>(f.store_path);
  std::vector<std::size_t> cases = accept::shard_cases(suite.cases.size(), shard.index, shard.count);
  std::int64_t acceptance_id = 0;
  std::vector<accept::case_result> committed;  // --resume: the results its run committed before it stopped
  if (!f.resume.empty()) {
    const std::string id_text = f.resume;
    if (!store) throw usage_error("--resume", "continues an acceptance run of a store: expected --store F with it");
    if (!f.shard.empty())
      throw usage_error("--resume", "continues the run's own cases (its shard): expected no --shard, got --shard " + f.shard);
    const auto id = store::parse_run_id(id_text);
    if (!id) throw usage_error("--resume", "expected an acceptance run id (a positive integer), got '" + id_text + "'");
    const auto run = store->find_acceptance(*id);
    if (!run) throw usage_error("--resume", "no acceptance run " + id_text + " in " + f.store_path);
    if (run->suite != suite.name)
      throw usage_error("--resume", "acceptance run " + id_text + " is of suite '" + run->suite + "': expected that " +
                                        "suite, got '" + suite.name + "' (" + f.suite_path + ")");
    if (run->status != "interrupted" && run->status != "stopped")
      throw usage_error("--resume", "acceptance run " + id_text + " is " + run->status +
                                        ": expected one that was interrupted (its process gone) or stopped");
    cases.clear();
    const json stored_cases = run->info.is_object() ? run->info.value("cases", json::array()) : json::array();
    for (const auto& c : stored_cases) {
      if (!c.is_number_unsigned() || c.get<std::size_t>() >= suite.cases.size())
        throw usage_error("--resume", "acceptance run " + id_text + " ran case index " + c.dump() + ", which '" +
                                          f.suite_path + "' does not have: the suite changed since");
      cases.push_back(c.get<std::size_t>());
    }
    for (const auto& r : store->acceptance_results_of(*id)) {
      const auto i = static_cast<std::size_t>(r.case_index);
      if (i >= suite.cases.size() || suite.cases[i].name != r.case_name)
        throw usage_error("--resume", "acceptance run " + id_text + "'s case " + std::to_string(i) + " is '" +
                                          r.case_name + "', which '" + f.suite_path + "' does not have there: the suite changed since");
      accept::case_result c;
      c.index = i, c.name = r.case_name, c.loop = r.loop, c.rig_id = r.rig_id, c.firmware_id = r.firmware_id;
      c.status = r.status, c.reason = r.reason, c.utc = r.utc;
      c.measured = accept::measurement::from_json(r.measured);
      committed.push_back(std::move(c));
      cases.erase(std::remove(cases.begin(), cases.end(), i), cases.end());
    }
    acceptance_id = *id;
    if (!store->resume_acceptance(acceptance_id))
      throw usage_error("--resume", "acceptance run " + id_text + " was taken over by another process meanwhile");
    std::cerr << fmt::format("rig accept {}: resuming acceptance run {}: {} cases committed, {} to run\n", suite.name,
                             acceptance_id, committed.size(), cases.size());
  }

  // Only now does anything start: the local rigs (stopped and reaped on every way out).
  std::vector<std::unique_ptr<local_rig>> local;
  std::shared_ptr<in_process_rigs> in_process;
  if (f.in_process) {
    // No process and no bus: each rig's plant and firmware stepped by its case thread.
    in_process = std::make_shared<in_process_rigs>();
    plantsim::plant_config plant;
    try {
      plant = in_process_preset(suite.preset);
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();  // "preset: ..."
      throw usage_error("preset", what.substr(what.find(": ") + 2));
    }
    const firmware::firmware_defect defect =
        f.local_defect.empty() ? firmware::firmware_defect::none : firmware::firmware_defect_of(f.local_defect);
    for (int i = 0; i < f.local_rigs; ++i)
      rigs.push_back(in_process->add("in-process-" + std::to_string(i), plant, 1, defect).rig_id());
  } else if (f.spawn_local) {
    for (int i = 0; i < f.local_rigs; ++i) {
      local_rig_options o;
      o.preset = suite.preset;
      o.lcm_url = f.lcm_url;
      if (!f.local_defect.empty()) o.ctrl_args = {"--defect", f.local_defect};
      local.push_back(std::make_unique<local_rig>(o));
      rigs.push_back(local.back()->rig_id());
    }
  }
  // The recording listens before the first case's first message (rig/recording.hpp).
  std::optional<run_recording> recording;
  try {
    recording.emplace(f.record, "accept", f.lcm_url, rigs);
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    throw usage_error(what.substr(0, what.find(": ")), what.substr(what.find(": ") + 2));
  }

  accept::run_options o;
  o.lcm_url = f.lcm_url;
  o.in_process = in_process;
  o.rig_ids = rigs;
  o.cases = cases;
  o.firmware_id = f.firmware_id;
  o.expected_preset = suite.preset;
  const std::string started = accept::utc_now();
  const std::string shard_text = f.shard.empty() ? "" : std::to_string(shard.index) + "/" + std::to_string(shard.count);
  int commits = 0;
  std::cerr << fmt::format("rig accept {}: {} of {} cases{} on {} rig{} ({})\n", suite.name, o.cases.size(),
                           suite.cases.size(), shard_text.empty() ? "" : ", shard " + shard_text, rigs.size(),
                           rigs.size() == 1 ? "" : "s", fmt::join(rigs, ", "));
  o.on_result = [&](const accept::case_result& c) {
    std::cerr << case_line(c) << "\n";
    if (!store) return;
    if (!acceptance_id)
      acceptance_id = store->begin_acceptance(
          suite.name, c.firmware_id,
          {{"suite_file", f.suite_path}, {"preset", suite.preset}, {"rigs", rigs}, {"shard", shard_text}, {"cases", o.cases}});
    store->add_acceptance_result(acceptance_id, {static_cast<int>(c.index), c.name, c.loop, c.rig_id, c.firmware_id,
                                                 c.utc, c.status, c.reason, c.measured.to_json()});
    // A deterministic kill point for the store's tests: right after the n-th commit, no clean-up at all.
    if (++commits == f.kill_after_results) ::raise(SIGKILL);
  };
  accept::suite_run run;
  run.suite = suite.name;
  if (!o.cases.empty()) run = accept::run_suite(suite, o, stop);  // (empty cases would mean all)
  // A resumed run's report: the results committed before, and the rest run now.
  run.cases.insert(run.cases.end(), committed.begin(), committed.end());
  std::sort(run.cases.begin(), run.cases.end(),
            [](const accept::case_result& a, const accept::case_result& b) { return a.index < b.index; });
  const json recorded = recording->finish();
  local.clear();  // the local rigs' processes end here, reaped, before the report

  const std::string status = run.stopped ? "stopped" : run.failed() + run.errors() > 0 ? "failed" : "passed";
  if (store && acceptance_id) store->finish_acceptance(acceptance_id, status, accept::report_json(run)["counts"]);
  if (!f.junit_path.empty()) {
    std::ofstream out(f.junit_path);
    out << accept::junit_xml(run, {host_name(), started, shard_text});
    if (!out) throw std::runtime_error("--junit: cannot write '" + f.junit_path + "'");
  }
  if (f.json) {
    json report = accept::report_json(run);
    if (!recorded.is_null()) report["recording"] = recorded;
    std::printf("%s\n", report.dump(2).c_str());
  }
  std::fflush(stdout);
  std::cerr << fmt::format("rig accept {}: {} passed, {} failed, {} errors of {} cases in {:.1f} s (firmware {}){}\n",
                           suite.name, run.passed(), run.failed(), run.errors(), run.cases.size(), run.duration_s,
                           run.firmware_ids().empty() ? "-" : run.firmware_ids(), run.stopped ? "; stopped" : "");
  if (run.stopped) throw CLI::RuntimeError(130);
  if (status == "failed") throw CLI::RuntimeError(relayrig::cli::kFailure);
}

}  // namespace

void add_accept_commands(CLI::App& app, const std::atomic<bool>& stop) {
  auto f = std::make_shared<accept_flags>();
  auto* cmd = app.add_subcommand("accept", "Run an acceptance suite on rigs (exit 0 all passed, 1 any failed, 2 bad suite)");
  cmd->add_option("SUITE", f->suite_path, "suite file (JSON, docs/accept.md)")->required();
  cmd->add_flag("--spawn-local", f->spawn_local, "start plantsim and rig ctrl here for the suite's preset, and stop them after");
  cmd->add_flag("--in-process", f->in_process,
                "simulate the suite's preset and the emulated firmware in this process, without the bus (the same "
                "plant and firmware code; injected faults act in plant time)");
  cmd->add_option("--local-rigs", f->local_rigs,
                  "with --spawn-local or --in-process: how many local rigs to spread the cases over")
      ->check(CLI::Range(1, 16))
      ->capture_default_str();
  cmd->add_option("--local-defect", f->local_defect,
                  "with --spawn-local or --in-process: the firmware built with --defect NAME (a broken firmware)");
  cmd->add_option("--rig-id", f->rig_id, "rig to run on (plant and controller on the bus)");
  cmd->add_option("--rigs", f->rigs, "several rigs, the cases spread over them: --rigs A,B,...")->delimiter(',');
  cmd->add_option("--shard", f->shard, "run shard I of N: the cases whose index modulo N is I - 1 (1-based)");
  cmd->add_option("--junit", f->junit_path, "write JUnit XML here");
  cmd->add_flag("--json", f->json, "print the report as JSON on stdout");
  cmd->add_option("--store", f->store_path, "SQLite file to keep every case result in (for rig history)");
  cmd->add_option("--firmware-id", f->firmware_id, "firmware id to keep the results under (default: the controller's heartbeat)");
  cmd->add_option("--lcm-url", f->lcm_url, "LCM provider URL")->capture_default_str();
  cmd->add_option("--resume", f->resume,
                  "continue acceptance run ID of --store (interrupted or stopped): the cases it did not commit run, "
                  "the report holds them all");
  // Hidden (no group): the store's tests kill the run at a deterministic point.
  cmd->add_option("--kill-after-results", f->kill_after_results, "")->group("")->check(CLI::Range(1, 100000));
  add_recording_flags(cmd, f->record);
  auto bus_key = std::make_shared<std::string>();
  relayrig::cli::add_bus_key_flag(cmd, *bus_key);
  cmd->callback([f, bus_key, &stop] {
    relayrig::cli::use_bus_key_flag(*bus_key);
    run_accept(*f, stop);
  });

  auto h = std::make_shared<std::pair<std::string, std::string>>("", "build/runs.sqlite");
  auto as_json = std::make_shared<bool>(false);
  auto* hist = app.add_subcommand("history", "A suite's results per firmware id, and the cases that regressed");
  hist->add_option("SUITE", h->first, "suite name (its \"suite\" field) or suite file")->required();
  hist->add_option("--store", h->second, "SQLite file of rig accept --store")->capture_default_str();
  hist->add_flag("--json", *as_json, "print the history as JSON");
  hist->callback([h, as_json] {
    std::string name = h->first;
    // A suite file names its suite.
    if (name.size() > 5 && name.substr(name.size() - 5) == ".json") {
      try {
        name = accept::load_suite(name).name;
      } catch (const std::invalid_argument& e) {
        throw usage_error("SUITE", e.what());
      }
    }
    const store::run_store store(h->second);
    const json history = accept::history_json(name, store.acceptance_results(name));
    if (*as_json) std::printf("%s\n", history.dump(2).c_str());
    else std::printf("%s", accept::history_text(history).c_str());
  });
}

}  // namespace relayrig::rig::cli
