#include "rig/cli/commands.hpp"

#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <fmt/core.h>
#include <spdlog/spdlog.h>

#include "bus/contract.hpp"
#include "rig/campaign.hpp"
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
};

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
  j["loop"] = j.value("loop", f.loop);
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

}  // namespace

void add_tune_command(CLI::App& app, const std::atomic<bool>& stop) {
  auto flags = std::make_shared<tune_flags>();
  auto* tune = app.add_subcommand("tune", "Run a relay tuning campaign on a rig over the bus and print the result as JSON");
  tune->add_option("--rig-id", flags->rig_id, "rig to tune (channels RIG.<id>.*)");
  tune->add_option("--lcm-url", flags->lcm_url, "LCM provider URL")->capture_default_str();
  tune->add_option("--store", flags->store_path, "SQLite file to keep the run in");
  tune->add_option("--request", flags->request_file, "campaign request as a JSON file (flags override it)");
  tune->add_option("--loop", flags->loop, "loop to tune")->check(CLI::IsMember({"scalar", "current_d", "current_q", "speed"}));
  tune->add_option("--delays", flags->delays, "inserted delays in whole samples, e.g. --delays 1,3,5")->delimiter(',');
  tune->add_option("--phase-margins", flags->margins, "phase margins [deg], e.g. --phase-margins 60,45")->delimiter(',');
  tune->add_option("--relay-amplitude", flags->relay_amplitude, "relay output U (plant-input unit)");
  tune->add_option("--filter-tc", flags->filter_tc_s, "relay filter T_f [s] (default T_s/0.3)");
  tune->add_option("--estimator", flags->estimator, "Nyquist-point estimator for the design")->check(CLI::IsMember({"fourier", "df"}));
  tune->add_flag("--no-validate", flags->no_validate, "skip the step test of each design");
  tune->add_option("--step-amplitude", flags->step_amplitude, "validation step size (loop-output unit)");
  tune->add_option("--record-samples", flags->record_samples, "relay test record length [samples]");
  tune->callback([flags, &stop] {
    campaign_request req;
    try {
      req = campaign_request::from_json(request_from_flags(*flags));
    } catch (const std::invalid_argument& e) {
      throw CLI::ValidationError(e.what());
    }
    std::unique_ptr<store::run_store> store;
    if (!flags->store_path.empty()) store = std::make_unique<store::run_store>(flags->store_path);
    campaign_observer obs;
    obs.on_event = [](const std::string& kind, int point, const json& payload) {
      spdlog::info("{}{} {}", kind, point >= 0 ? fmt::format(" #{}", point) : "", payload.dump().substr(0, 160));
    };
    const campaign_outcome out = run_campaign(req, flags->lcm_url, store.get(), obs, stop);
    const json j{{"campaign_id", out.campaign_id}, {"run_id", out.run_id},     {"status", out.status},
                 {"error", out.error},             {"points", out.points},     {"truth_nyquist", out.truth_nyquist},
                 {"losses", out.losses},           {"de_energised", out.de_energised}};
    std::printf("%s\n", j.dump(2).c_str());
    std::fflush(stdout);
    // A request that does not fit the plant is bad input (exit 2, the field named);
    // a stop by SIGINT/SIGTERM exits 130 once the rig is de-energised.
    if (out.status == "refused") throw CLI::ValidationError(out.error);
    if (out.status == "stopped") throw CLI::RuntimeError(130);
    if (out.status == "failed") throw std::runtime_error("campaign failed: " + out.error);
  });
}

}  // namespace relayrig::rig::cli
