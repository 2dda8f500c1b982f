#pragma once
// The dashboard's back end (`rig serve`, and the server of `rig demo`): the web
// server on one side; on the other, a listener on the bus (heartbeats, plant
// status, tuning events and test records of every rig, relayed to the browsers
// over /ws) and the run store (history, details). Campaigns asked for through
// POST /api/campaigns run in a worker thread, one at a time per rig.
//
// Accounts and roles are the web server's (web/auth.hpp); the back end says
// which role each route needs and keeps the audit log in the store. The
// emergency stop (POST /api/rigs/<id>/disarm, disarm()) is open to anyone
// signed in: docs/web.md, "Emergency stop".
#include <atomic>
#include <functional>
#include <chrono>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "dashboard/frames.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "rig/campaign.hpp"
#include "rig/cascade.hpp"
#include "rig/experiment_checks.hpp"
#include "store/run_store.hpp"
#include "web/auth.hpp"

namespace relayrig::web {
class server;
}
namespace relayrig::bus {
class lcm_bus;
}

namespace relayrig::dashboard {

struct backend_options {
  std::string lcm_url;
  std::string address = "127.0.0.1";
  unsigned short port = 8080;  // 0 = any free port
  std::string static_dir;      // "" = the dashboard staged in the build tree
  web::auth_options auth = {};  // tokens file ("" = open: loopback only), sessions, failed sign-ins
  std::vector<std::string> allowed_hosts = {};  // Host names accepted; empty = the address, localhost, 127.0.0.1
  std::string tls_cert_file = {};  // PEM; with tls_key_file the dashboard is served over TLS only
  std::string tls_key_file = {};
  std::size_t max_ws_clients = 64;      // web::server_options: WebSocket clients at once (docs/web.md, "Limits")
  std::size_t max_ws_per_address = 8;   // of those, from one client address
  // How long after a user's action on a rig (a campaign started, stopped or
  // ended, the emergency stop) user_holds() stays true: `rig demo` starts nothing then.
  double user_hold_s = 60.0;  // [s]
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
  // std::invalid_argument for a bad request, std::runtime_error if the rig is busy
  // or, unless `by_user`, held by an emergency stop (a user's campaign releases it).
  // A user's campaign is never refused for one that is not a user's (`rig demo`'s):
  // that one is stopped ("yielded to a campaign started from the dashboard"),
  // and the user's is accepted at once; its thread starts it once the other has
  // ended, de-energised (a stopped campaign ends within its 10 ms stop poll and
  // the bounded de-energising). No server thread waits for it.
  std::string start_campaign(const rig::campaign_request& request, bool by_user = false);
  // The same for a cascade (rig/cascade.hpp): its stages one after the other on
  // the rig, each a campaign of its own in the store; returns the cascade's id.
  std::string start_cascade(const rig::cascade_request& request, bool by_user = false);
  bool campaign_running(const std::string& rig_id) const;
  // A user's campaign runs on the rig, or a user acted on it (started or stopped a
  // campaign, pressed the emergency stop) or a user's campaign ended within
  // options.user_hold_s: the demo yields.
  bool user_holds(const std::string& rig_id) const;
  // The emergency stop: MODE_DISABLED to the rig's controller at once (re-sent for
  // kDisarmResendS), the campaign this back end runs on the rig stopped with the
  // reason "emergency stop", and, once the controller acknowledged (or after
  // kDisarmAckWaitS), a reset scenario to the plant unless it holds a latched
  // fault. Waits at most kDisarmAckWaitS for the acknowledgement. Thread-safe.
  // `by` names who pressed it, for the log.
  disarm_outcome disarm(const std::string& rig_id, const std::string& by);
  // Since disarm(), until a user's campaign: campaigns not started by a user are refused.
  bool emergency_stopped(const std::string& rig_id) const;
  // Stops the campaign this back end runs whose id is `campaign_id` (or, for a
  // cascade, one of its stages `<campaign_id>-k`), with the reason `reason`: it
  // ends "stopped" with that reason in its outcome, events and run, de-energised
  // as on every way out. Waits at most `wait_s` for it to end. Nothing (the
  // running campaign's id empty) when no campaign of that id runs. Thread-safe.
  stop_outcome stop_campaign(const std::string& campaign_id, const std::string& reason, double wait_s = kStopWaitS);
  static constexpr double kStopWaitS = 2.0;
  static constexpr double kDisarmAckWaitS = 0.5;
  static constexpr double kDisarmResendS = 1.0;
  // The rig's plant as the bus has described it so far (ground truth, heartbeats).
  rig::plant_facts plant_facts(const std::string& rig_id) const;
  // Waits (bounded) for every running campaign to end.
  void join_campaigns();

 private:
  // What stops one running campaign: the back end stopping, or an emergency stop.
  struct campaign_control {
    std::atomic<bool> stop{false};
    std::string campaign_id;
    std::string rig_id;
    bool by_user = false;  // started through the API (else by this process: rig demo)
    std::mutex reason_mutex;
    std::string reason;  // why `stop` was raised ("emergency stop", "stopped from the dashboard by ..."); "" for a shutdown
    void stop_for(const std::string& why, bool overrides = false) {
      {
        std::lock_guard lock(reason_mutex);
        if (reason.empty() || overrides) reason = why;  // the first reason stands, but an emergency stop's
      }
      stop.store(true);
    }
    std::string stop_reason() {
      std::lock_guard lock(reason_mutex);
      return reason;
    }
  };
  // A MODE_DISABLED sent by disarm(): re-sent until `until`, its acknowledgement awaited.
  struct pending_disarm {
    ctrl_command_t command{};
    std::chrono::steady_clock::time_point until{};
    bool acknowledged = false;
    std::int64_t effective_step = 0;
  };
  // What the back end last heard of a rig's plant, for the emergency stop's scenario.
  struct plant_seen {
    bool heard = false;
    std::int8_t mode = 0;
    std::int32_t fault_flags = 0;
  };

  // Runs `job` on the rig in the background under the rules of start_campaign.
  using campaign_job = std::function<std::string(const std::string& id, const rig::campaign_observer& obs,
                                                 const std::atomic<bool>& stop)>;
  std::string start_job(const std::string& rig_id, bool by_user, campaign_job job);
  void listen_bus();
  void resend_disarms();
  void publish_command(const std::string& rig_id, const ctrl_command_t& c);
  void broadcast(nlohmann::json frame);  // stamped (seq, t_wall_us): the one way frames reach /ws
  // The id of the run in this back end's store that a campaign is (events carry
  // only the campaign id; a campaign of `rig tune --store other.sqlite` has none here).
  std::optional<std::int64_t> run_of_campaign(const std::string& campaign_id);

  backend_options options_;
  store::run_store& store_;
  std::unique_ptr<web::server> server_;
  frames::broadcast_stamper stamper_;
  std::atomic<bool> stop_{false};
  std::thread bus_thread_;
  mutable std::mutex mutex_;
  std::vector<rig_seen> rigs_;                    // last snapshot of the heartbeat monitor
  std::map<std::string, std::int64_t> run_ids_;   // by campaign id (bus thread only)
  std::map<std::string, std::thread> campaigns_;  // by rig id
  std::map<std::string, bool> running_;           // by rig id
  std::map<std::string, std::shared_ptr<campaign_control>> controls_;  // by rig id, of the running campaign
  std::map<std::string, rig::plant_facts> plants_;  // by rig id
  std::map<std::string, plant_seen> plant_status_;  // by rig id
  std::map<std::string, pending_disarm> disarms_;   // by rig id
  std::map<std::string, bool> estopped_;            // by rig id: disarmed, no user campaign since
  std::map<std::string, std::chrono::steady_clock::time_point> user_acted_;  // by rig id: a user's last action
  void note_user_action(const std::string& rig_id);  // the caller holds mutex_
  std::condition_variable disarm_acked_;
  std::condition_variable campaign_ended_;         // notified when a campaign's thread is done
  std::mutex publish_mutex_;                        // the publisher is not for concurrent use
  std::unique_ptr<bus::lcm_bus> publisher_;         // the emergency stop's, apart from the listener's
  std::int64_t next_disarm_request_ = 0;
};

}  // namespace relayrig::dashboard
