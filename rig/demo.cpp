#include "rig/demo.hpp"

#include <chrono>
#include <cstdio>
#include <memory>
#include <thread>

#include "bus/contract.hpp"
#include "rig/campaign.hpp"
#include "rig/child_process.hpp"
#include "rig/store.hpp"

namespace relayrig::rig {
namespace {

struct demo_flags {
  std::string rig_id = "demo";
  std::string lcm_url = bus::kDefaultLcmUrl;
  std::string preset = "seed1-first-order";
  std::string store_path = "build/demo-runs.sqlite";
  int campaigns = 0;  // 0 = until stopped
};

void sleep_unless_stopped(std::chrono::milliseconds d, const std::atomic<bool>& stop) {
  const auto end = std::chrono::steady_clock::now() + d;
  while (!stop.load() && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(50));
}

}  // namespace

void add_demo_command(CLI::App& app, const std::atomic<bool>& stop) {
  auto f = std::make_shared<demo_flags>();
  auto* demo = app.add_subcommand("demo", "Bring up a simulated rig and run tuning campaigns on it (Ctrl-C stops)");
  demo->add_option("--rig-id", f->rig_id, "rig id")->capture_default_str();
  demo->add_option("--lcm-url", f->lcm_url, "LCM provider URL")->capture_default_str();
  demo->add_option("--preset", f->preset, "plantsim preset")->capture_default_str();
  demo->add_option("--store", f->store_path, "SQLite file for the runs")->capture_default_str();
  demo->add_option("--campaigns", f->campaigns, "campaigns to run (0 = until stopped)")->check(CLI::NonNegativeNumber);
  demo->callback([f, &stop] {
    if (!bus::valid_rig_id(f->rig_id)) throw CLI::ValidationError("--rig-id", "expected 1-32 characters of [A-Za-z0-9_-]");
    const std::string bin = executable_dir();
    run_store store(f->store_path);
    std::fprintf(stderr, "rig demo: rig '%s' on %s; runs kept in %s\n", f->rig_id.c_str(), f->lcm_url.c_str(),
                 f->store_path.c_str());
    child_process plant({bin + "/plantsim", "run", "--preset", f->preset, "--rig-id", f->rig_id, "--mode", "lockstep",
                         "--lcm-url", f->lcm_url});
    child_process ctrl({bin + "/rig", "ctrl", "--rig-id", f->rig_id, "--lcm-url", f->lcm_url});
    campaign_request req;
    req.rig_id = f->rig_id;
    req.delays_samples = {1, 3, 5, 7, 9};
    req.phase_margins_deg = {60.0, 45.0, 30.0};
    campaign_observer obs;
    obs.on_event = [](const std::string& kind, int point, const nlohmann::json& payload) {
      if (kind == "gains_designed" || kind == "campaign_finished" || kind == "error")
        std::fprintf(stderr, "rig demo: %s #%d %s\n", kind.c_str(), point, payload.dump().substr(0, 200).c_str());
    };
    for (int n = 0; !stop.load() && (f->campaigns == 0 || n < f->campaigns); ++n) {
      if (!plant.running() || !ctrl.running()) throw std::runtime_error("rig demo: a rig process exited; see its messages above");
      const auto out = run_campaign(req, f->lcm_url, &store, obs, stop);
      std::fprintf(stderr, "rig demo: campaign %s %s (run %lld)%s%s\n", out.campaign_id.c_str(), out.status.c_str(),
                   static_cast<long long>(out.run_id), out.error.empty() ? "" : ": ", out.error.c_str());
      sleep_unless_stopped(std::chrono::seconds(2), stop);
    }
  });
}

}  // namespace relayrig::rig
