
#include <chrono>
#include <cstdio>
#include <memory>
#include <thread>
#include <spdlog/spdlog.h>

#include "bus/contract.hpp"
#include "cli/entry.hpp"
#include "dashboard/backend.hpp"
#include "rig/campaign.hpp"
#include "rig/child_process.hpp"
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

  // The back end's options, after the checks that name a flag (exit 2).
  dashboard::backend_options backend() const {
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

  // rig demo: a whole simulated rig plus the dashboard, campaigns one after the other.
  auto f = std::make_shared<server_flags>();
  auto rig_id = std::make_shared<std::string>("demo");
  auto preset = std::make_shared<std::string>("seed1-first-order");
  auto campaigns = std::make_shared<int>(0);
  auto* demo = app.add_subcommand("demo", "Bring up a simulated rig, the dashboard and tuning campaigns (Ctrl-C stops)");
  add_server_flags(demo, *f);
  demo->add_option("--rig-id", *rig_id, "rig id")->capture_default_str();
  demo->add_option("--preset", *preset, "plantsim preset")->capture_default_str();
  demo->add_option("--campaigns", *campaigns, "campaigns to run, then exit (0 = until stopped)")
      ->check(CLI::NonNegativeNumber);
  demo->callback([f, rig_id, preset, campaigns, &stop] {
    if (!bus::valid_rig_id(*rig_id)) throw CLI::ValidationError("--rig-id", bus::rig_id_expectation(*rig_id));
    const auto started = std::chrono::steady_clock::now();
    const std::string bin = executable_dir();
    const dashboard::backend_options options = f->backend();
    store::run_store store(f->store_path);
    dashboard::backend board(options, store);
    board.start();
    spdlog::info("dashboard on {} ({}) — rig '{}' ({}) on {}; runs kept in {}; Ctrl-C stops", f->url(board.port()),
                 f->access(), *rig_id, *preset, f->lcm_url, f->store_path);
    child_process plant({bin + "/plantsim", "run", "--preset", *preset, "--rig-id", *rig_id, "--mode", "lockstep",
                         "--lcm-url", f->lcm_url});
    child_process ctrl({bin + "/rig", "ctrl", "--rig-id", *rig_id, "--lcm-url", f->lcm_url});
    campaign_request req;
    req.rig_id = *rig_id;
    req.delays_samples = {1, 3, 5, 7, 9};
    req.phase_margins_deg = {60.0, 45.0, 30.0};
    for (int n = 0; !stop.load() && (*campaigns == 0 || n < *campaigns); ++n) {
      if (!plant.running() || !ctrl.running()) throw std::runtime_error("rig demo: a rig process exited; see its messages above");
      // A browser may have started one through the dashboard: wait for it. After an
      // emergency stop the demo starts nothing until a user's campaign releases the rig.
      bool told = false;
      while (!stop.load() && (board.campaign_running(*rig_id) || board.emergency_stopped(*rig_id))) {
        if (!told && board.emergency_stopped(*rig_id))
          spdlog::warn("emergency stop: the demo's campaigns wait for one started from the page");
        told = told || board.emergency_stopped(*rig_id);
        wait_until_stopped(stop, std::chrono::milliseconds(200));
      }
      try {
        const std::string id = board.start_campaign(req);
        spdlog::info("campaign {} started", id);
      } catch (const std::runtime_error&) {
        continue;  // lost the race with a browser's campaign
      }
      while (!stop.load() && board.campaign_running(*rig_id)) wait_until_stopped(stop, std::chrono::milliseconds(200));
      // The README's cold-start figure: how long after start the dashboard has a finished run.
      spdlog::info("campaign {} ended {:.1f} s after the demo started", n + 1,
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
      wait_until_stopped(stop, std::chrono::seconds(3));
    }
    board.stop();
  });
}

}  // namespace relayrig::rig::cli
