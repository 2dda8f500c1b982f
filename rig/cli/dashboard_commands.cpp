
#include <chrono>
#include <cstdio>
#include <memory>
#include <thread>
#include <spdlog/spdlog.h>

#include "bus/contract.hpp"
#include "cli/bus_key_flag.hpp"
#include "cli/entry.hpp"
#include "dashboard/backend.hpp"
#include "rig/campaign.hpp"
#include "rig/cascade.hpp"
#include "rig/local_rig.hpp"
#include "rig/cli/commands.hpp"
#include "store/run_store.hpp"
#include "web/server.hpp"
#include "web/tokens.hpp"

namespace relayrig::rig::cli {
namespace {

struct server_flags {
  std::string lcm_url = bus::kDefaultLcmUrl;
  std::string store_path = "build/runs.sqlite";
  std::string address = "127.0.0.1";
  unsigned short port = 8080;
  std::string static_dir;
  std::string tokens_file;
  std::vector<std::string> allowed_hosts;
  std::string tls_cert, tls_key;
  std::size_t max_ws_clients = 64, max_ws_per_address = 8;
  std::string bus_key;

  // The back end's options, after the checks that name a flag (exit 2); sets
  // this process's bus key (--bus-key) before the back end opens the bus.
  dashboard::backend_options backend() const {
    relayrig::cli::use_bus_key_flag(bus_key);
    if (tokens_file.empty() && !web::is_loopback_address(address))
      throw relayrig::cli::usage_error(
          "--address", "expected a loopback address (127.0.0.1, ::1) without --tokens FILE, got '" + address +
                           "': beyond loopback anyone who reaches the port could start a relay test (rig token add "
                           "makes tokens; docs/deploy.md)");
    if (!tokens_file.empty()) {
      try {
        web::read_tokens_file(tokens_file);
      } catch (const std::invalid_argument& e) {
        throw relayrig::cli::usage_error("--tokens", std::string("expected a tokens file of rig token add: ") + e.what());
      }
    }
    if (tls_cert.empty() != tls_key.empty())
      throw relayrig::cli::usage_error(tls_cert.empty() ? "--tls-cert" : "--tls-key",
                                       "expected --tls-cert and --tls-key together");
    dashboard::backend_options o;
    o.lcm_url = lcm_url;
    o.address = address;
    o.port = port;
    o.static_dir = static_dir;
    o.auth.tokens_file = tokens_file;
    o.allowed_hosts = allowed_hosts;
    o.tls_cert_file = tls_cert;
    o.tls_key_file = tls_key;
    o.max_ws_clients = max_ws_clients;
    o.max_ws_per_address = max_ws_per_address;
    return o;
  }
  std::string url(unsigned short bound) const {
    const std::string host = address.find(':') != std::string::npos ? "[" + address + "]" : address;
    return (tls_cert.empty() ? "http://" : "https://") + host + ":" + std::to_string(bound);
  }
  std::string access() const {
    return tokens_file.empty() ? "open (loopback, no tokens)" : "tokens of " + tokens_file;
  }
};

void add_server_flags(CLI::App* cmd, server_flags& f) {
  cmd->add_option("--lcm-url", f.lcm_url, "LCM provider URL")->capture_default_str();
  relayrig::cli::add_bus_key_flag(cmd, f.bus_key);
  cmd->add_option("--store", f.store_path, "SQLite file of the runs")->capture_default_str();
  cmd->add_option("--address", f.address, "address the dashboard listens on (beyond loopback: --tokens)")
      ->capture_default_str();
  cmd->add_option("--port", f.port, "dashboard port (0 = any free port)")->capture_default_str();
  cmd->add_option("--static-dir", f.static_dir, "dashboard files (default: the ones staged in the build tree)");
  cmd->add_option("--tokens", f.tokens_file, "tokens file of rig token add: every request signs in with a role");
  cmd->add_option("--allowed-host", f.allowed_hosts,
                  "a Host name (or name:port) the dashboard answers to, repeatable (default: the address, "
                  "localhost, 127.0.0.1)");
  cmd->add_option("--tls-cert", f.tls_cert, "PEM certificate chain: serve HTTPS and WSS only");
  cmd->add_option("--tls-key", f.tls_key, "PEM private key of --tls-cert");
  cmd->add_option("--max-ws-clients", f.max_ws_clients, "WebSocket clients at once (beyond: 503)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{10000}))
      ->capture_default_str();
  cmd->add_option("--max-ws-per-address", f.max_ws_per_address,
                  "WebSocket clients at once from one address (a browser's tabs; beyond: 503)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{10000}))
      ->capture_default_str();
}

void wait_until_stopped(const std::atomic<bool>& stop, std::chrono::milliseconds d) {
  const auto end = std::chrono::steady_clock::now() + d;
  while (!stop.load() && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(50));
}

}  // namespace

void add_dashboard_commands(CLI::App& app, const std::atomic<bool>& stop) {
  // rig serve: the dashboard and its back end alone, for rigs that run elsewhere.
  auto serve_flags = std::make_shared<server_flags>();
  auto* serve = app.add_subcommand("serve", "Serve the dashboard for the rigs on the bus (Ctrl-C stops)");
  add_server_flags(serve, *serve_flags);
  serve->callback([serve_flags, &stop] {
    const dashboard::backend_options options = serve_flags->backend();
    store::run_store store(serve_flags->store_path);
    dashboard::backend board(options, store);
    board.start();
    spdlog::info("dashboard on {}, {}, bus {}, runs in {}", serve_flags->url(board.port()), serve_flags->access(),
                 serve_flags->lcm_url, serve_flags->store_path);
    while (!stop.load()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    board.stop();
  });

  // rig demo: simulated rigs plus the dashboard, the main job first: the PMSM
  // cascade (current d, q, then speed on the chosen current gains), then seed
  // 1's study on its first-order plant, alternating. One rig runs at a time (a
  // lockstep rig keeps a core busy even when idle, and this may be a 2-core
  // machine): each job starts its local rig and stops it after.
  auto f = std::make_shared<server_flags>();
  auto rig_id = std::make_shared<std::string>("demo");
  auto preset = std::make_shared<std::string>();
  auto campaigns = std::make_shared<int>(0);
  auto yield_s = std::make_shared<double>(60.0);
  auto* demo = app.add_subcommand("demo", "Bring up simulated rigs, the dashboard and tuning campaigns (Ctrl-C stops)");
  add_server_flags(demo, *f);
  demo->add_option("--rig-id", *rig_id, "rig id of the seed 1 study's rig (the PMSM's is <id>-pmsm)")->capture_default_str();
  demo->add_option("--preset", *preset,
                   "run only this plantsim preset: seed 1's study on a first-order plant, the cascade on a drive "
                   "(default: the PMSM cascade and seed 1's study, alternating)");
  demo->add_option("--campaigns", *campaigns, "jobs to run (a cascade or a study each), then exit (0 = until stopped)")
      ->check(CLI::NonNegativeNumber);
  demo->add_option("--yield-s", *yield_s,
                   "after a user's action on a rig (a campaign started or stopped, the emergency stop), start "
                   "nothing there for this long [s]; a user's campaign always stops the demo's at once")
      ->check(CLI::Range(0.0, 86400.0))
      ->capture_default_str();
  demo->callback([f, rig_id, preset, campaigns, yield_s, &stop] {
    if (!bus::valid_rig_id(*rig_id)) throw CLI::ValidationError("--rig-id", bus::rig_id_expectation(*rig_id));
    if (!bus::valid_rig_id(*rig_id + "-pmsm"))
      throw CLI::ValidationError("--rig-id", bus::rig_id_expectation(*rig_id + "-pmsm"));
    struct demo_job {
      std::string preset, rig_id;
      bool drive = false;  // a machine (pole pairs): the cascade; else seed 1's study
    };
    std::vector<demo_job> jobs;
    if (preset->empty()) jobs = {{"ema-pmsm-10pp", *rig_id + "-pmsm"}, {"seed1-first-order", *rig_id}};
    else jobs = {{*preset, *rig_id}};
    for (auto& j : jobs) {
      try {
        j.drive = preset_pole_pairs(executable_dir(), j.preset) > 0;
      } catch (const std::invalid_argument& e) {
        throw CLI::ValidationError("--preset", e.what());
      }
    }
    const auto started = std::chrono::steady_clock::now();
    dashboard::backend_options options = f->backend();
    options.user_hold_s = *yield_s;
    store::run_store store(f->store_path);
    dashboard::backend board(options, store);
    board.start();
    spdlog::info("dashboard on {} ({}) on {}; runs kept in {}; Ctrl-C stops", f->url(board.port()), f->access(),
                 f->lcm_url, f->store_path);
    for (int n = 0; !stop.load() && (*campaigns == 0 || n < *campaigns); ++n) {
      const demo_job& job = jobs[static_cast<std::size_t>(n) % jobs.size()];
      local_rig_options o;
      o.preset = job.preset;
      o.lcm_url = f->lcm_url;
      o.rig_id = job.rig_id;
      local_rig rig(o);  // plantsim and rig ctrl (built for the preset's pole pairs), stopped on every way out
      // A drive gets the cascade (small grids: a demo, not a study), a first-order plant seed 1's Table 1-2 grid.
      const bool drive = job.drive;
      nlohmann::json request = drive ? nlohmann::json::parse(R"({"loop": "cascade",
          "current": {"delays_samples": [1, 3, 5], "phase_margins_deg": [60, 45, 30], "relay_amplitude": 10},
          "speed": {"delays_samples": [3, 4, 5], "phase_margins_deg": [60, 45, 30], "relay_amplitude": 2,
                    "speed_rad_s": 50, "record_samples": 700, "validation_samples": 250},
          "select": {"rule": "fastest_within_overshoot", "max_overshoot_pct": 25}})")
                                     : nlohmann::json{{"delays_samples", {1, 3, 5, 7, 9}}, {"phase_margins_deg", {60.0, 45.0, 30.0}}};
      request["rig_id"] = job.rig_id;
      request["preset"] = job.preset;
      spdlog::info("rig '{}' ({}): {}", job.rig_id, job.preset, drive ? "the cascade" : "seed 1's study");
      // The demo yields to a user: a campaign started from the page stops the demo's
      // (dashboard::backend::start_campaign), and while it runs, or for --yield-s after
      // a user's action, the demo starts nothing and keeps the rig up. After an
      // emergency stop it starts nothing until a user's campaign releases the rig.
      bool told = false, started_one = false;
      while (!stop.load() && !started_one) {
        if (!rig.running()) throw std::runtime_error("rig demo: a rig process exited; see its messages above");
        if (board.campaign_running(job.rig_id) || board.emergency_stopped(job.rig_id) || board.user_holds(job.rig_id)) {
          if (!told && board.emergency_stopped(job.rig_id))
            spdlog::warn("emergency stop: the demo's campaigns wait for one started from the page");
          told = told || board.emergency_stopped(job.rig_id);
          wait_until_stopped(stop, std::chrono::milliseconds(200));
          continue;
        }
        try {
          const std::string id = drive ? board.start_cascade(cascade_request::from_json(request))
                                       : board.start_campaign(campaign_request::from_json(request));
          spdlog::info("campaign {} started", id);
          started_one = true;
        } catch (const std::runtime_error&) {
          wait_until_stopped(stop, std::chrono::milliseconds(200));  // lost the race with a browser's campaign
        }
      }
      while (!stop.load() && (board.campaign_running(job.rig_id) || board.user_holds(job.rig_id)))
        wait_until_stopped(stop, std::chrono::milliseconds(200));
      // Ctrl-C: the campaign de-energises the rig while its processes still run.
      if (stop.load()) board.stop();
      // The README's cold-start figure: how long after start the dashboard has a finished run.
      spdlog::info("campaign {} ended {:.1f} s after the demo started", n + 1,
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
      wait_until_stopped(stop, std::chrono::seconds(3));
    }
    board.stop();
  });
}

}  // namespace relayrig::rig::cli
