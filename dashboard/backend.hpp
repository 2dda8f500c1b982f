#pragma once
// The dashboard's back end (`rig serve`, and the server of `rig demo`): the web
// server on one side; on the other, a listener on the bus (heartbeats, plant
// status, tuning events and test records of every rig, relayed to the browsers
// over /ws) and the run store (history, details). Campaigns asked for through
// POST /api/campaigns run in a worker thread, one at a time per rig.
#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "dashboard/frames.hpp"
#include "rig/campaign.hpp"
#include "rig/experiment_checks.hpp"
#include "store/run_store.hpp"

namespace relayrig::web {
class server;
}

namespace relayrig::dashboard {

struct backend_options {
  std::string lcm_url;
  std::string address = "127.0.0.1";
  unsigned short port = 8080;  // 0 = any free port
  std::string static_dir;      // "" = the dashboard staged in the build tree
};

class backend {
 public:
  backend(backend_options options, store::run_store& store);
  ~backend();
  backend(const backend&) = delete;
  backend& operator=(const backend&) = delete;

  void start();  // binds the port (throws naming it) and starts the bus listener
  void stop();   // stops campaigns, the listener and the server
  unsigned short port() const;

  // Starts a campaign in the background; returns its id. Throws
  // std::invalid_argument for a bad request, std::runtime_error if the rig is busy.
  std::string start_campaign(const rig::campaign_request& request);
  bool campaign_running(const std::string& rig_id) const;
  // The rig's plant as the bus has described it so far (ground truth, heartbeats).
  rig::plant_facts plant_facts(const std::string& rig_id) const;
  // Waits (bounded) for every running campaign to end.
  void join_campaigns();

 private:
  void listen_bus();
  void broadcast(const nlohmann::json& frame);
  // The id of the run in this back end's store that a campaign is (events carry
  // only the campaign id; a campaign of `rig tune --store other.sqlite` has none here).
  std::optional<std::int64_t> run_of_campaign(const std::string& campaign_id);

  backend_options options_;
  store::run_store& store_;
  std::unique_ptr<web::server> server_;
  std::atomic<bool> stop_{false};
  std::thread bus_thread_;
  mutable std::mutex mutex_;
  std::vector<rig_seen> rigs_;                    // last snapshot of the heartbeat monitor
  std::map<std::string, std::int64_t> run_ids_;   // by campaign id (bus thread only)
  std::map<std::string, std::thread> campaigns_;  // by rig id
  std::map<std::string, bool> running_;           // by rig id
  std::map<std::string, rig::plant_facts> plants_;  // by rig id
};

}  // namespace relayrig::dashboard
