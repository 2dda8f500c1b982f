#include "dashboard/backend.hpp"

#include "dashboard/design_view.hpp"
#include "dashboard/history_view.hpp"

#include <fmt/core.h>

#include <cctype>
#include <chrono>
#include <cstdio>
#include <random>

#include <spdlog/spdlog.h>

#include "bus/contract.hpp"
#include "bus/heartbeat.hpp"
#include "bus/lcm_bus.hpp"
#include "realtime/clock.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"
#include "rig/experiment_checks.hpp"
#include "web/server.hpp"
#include "web/static_files.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;
using namespace std::chrono;
namespace ch = bus::channel_name;
std::string every_rig(std::string_view name) { return bus::any_rig_channel(name); }

web::http_reply reply(int status, const json& body) { return {status, body.dump(), "application/json"}; }
web::http_reply error_reply(int status, const std::string& what) { return {status, web::json_error(what), "application/json"}; }

constexpr const char* kVersion = "relayrig 0.1.0";

// A campaign id as rig::new_campaign_id() makes them ("c-" and hex digits), a cascade's stage's ("-k" added).
bool valid_campaign_id(const std::string& id) {
  if (id.empty() || id.size() > 64) return false;
  for (const char c : id)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') return false;
  return true;
}

// The <id> of `<prefix><id><action>` (POST /api/rigs/<id>/disarm, /api/campaigns/<id>/stop); nothing for another path.
std::optional<std::string> id_before_action(const std::string& path, const std::string& prefix, const std::string& action) {
  const std::string rest = path.substr(prefix.size());
  const auto slash = rest.find('/');
  if (slash == std::string::npos || rest.substr(slash) != action) return std::nullopt;
  return rest.substr(0, slash);
}

// A query's limit=N in [1, max] (default `otherwise`); nothing for a bad one.
std::optional<int> limit_of(const web::http_request& r, int otherwise, int max) {
  const auto it = r.query.find("limit");
  if (it == r.query.end()) return otherwise;
  try {
    std::size_t used = 0;
    const int limit = std::stoi(it->second, &used);
    if (used == it->second.size() && limit >= 1 && limit <= max) return limit;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

}  // namespace

backend::backend(backend_options options, store::run_store& store) : options_(std::move(options)), store_(store) {
  web::server_options so;
  so.address = options_.address;
  so.port = options_.port;
  so.static_dir = options_.static_dir.empty() ? web::default_static_dir() : options_.static_dir;
  so.auth = options_.auth;
  so.allowed_hosts = options_.allowed_hosts;
  so.tls_cert_file = options_.tls_cert_file;
  so.tls_key_file = options_.tls_key_file;
  so.max_ws_clients = options_.max_ws_clients;
  so.max_ws_per_address = options_.max_ws_per_address;
  server_ = std::make_unique<web::server>(so);  // throws for a bad tokens file, TLS key, or an open non-loopback bind
  publisher_ = std::make_unique<bus::lcm_bus>(options_.lcm_url);
  std::random_device rd;
  next_disarm_request_ = (static_cast<std::int64_t>(rd()) << 20) & 0x7fffffffffffLL;

  // Who did what, in the store beside the runs (never a token: the server hands over its id).
  server_->on_audit([this](const web::audit_record& a) {
    try {
      store_.add_audit({a.utc, a.token_id, web::role_name(a.level), a.client_address, a.method, a.path, a.status});
    } catch (const std::exception& e) {
      spdlog::error("audit log: {}", e.what());
    }
  });
  server_->route("GET", "/api/health", [](const web::http_request&) {
    return reply(200, frames::health(kVersion, bus::kContractVersion));
  }, web::role::none);  // for monitors: it tells nothing but the version
  server_->route("GET", "/api/audit", [this](const web::http_request& r) {
    const auto limit = limit_of(r, 100, 10000);
    if (!limit) return error_reply(400, "limit: expected an integer in [1, 10000], got '" + r.query.at("limit") + "'");
    return reply(200, frames::audit_reply(store_.list_audit(*limit)));
  }, web::role::admin);
  // POST /api/rigs/<id>/disarm: anyone signed in may stop a rig.
  server_->route("POST", "/api/rigs/", [this](const web::http_request& r) {
    const auto rig_id = id_before_action(r.path, "/api/rigs/", "/disarm");
    if (!rig_id) return error_reply(404, "path: expected POST /api/rigs/<rig_id>/disarm, got POST " + r.path);
    if (!bus::valid_rig_id(*rig_id))
      return error_reply(400, "rig_id: expected 1-32 characters of [A-Za-z0-9_-], got '" + *rig_id + "'");
    const disarm_outcome d = disarm(*rig_id, r.who.token_id.empty() ? r.client_address : r.who.token_id);
    return reply(d.acknowledged ? 200 : 202, frames::disarm_reply(d));
  }, web::role::viewer);
  // POST /api/campaigns/<campaign_id>/stop: an operator ends a campaign this back end runs.
  server_->route("POST", "/api/campaigns/", [this](const web::http_request& r) {
    const auto id_of = id_before_action(r.path, "/api/campaigns/", "/stop");
    if (!id_of) return error_reply(404, "path: expected POST /api/campaigns/<campaign_id>/stop, got POST " + r.path);
    const std::string& id = *id_of;
    if (!valid_campaign_id(id))
      return error_reply(400, "campaign_id: expected 1-64 characters of [A-Za-z0-9_-], got '" + id + "'");
    const std::string reason =
        "stopped from the dashboard" + (r.who.token_id.empty() ? std::string() : " by " + r.who.token_id);
    const stop_outcome s = stop_campaign(id, reason);
    if (s.campaign_id.empty()) return error_reply(404, "campaign " + id + ": not running on this dashboard");
    return reply(s.ended ? 200 : 202, frames::stop_reply(s));
  }, web::role::operator_);
  server_->route("GET", "/api/rigs", [this](const web::http_request&) {
    std::lock_guard lock(mutex_);
    return reply(200, frames::rigs_reply(rigs_));
  });
  server_->route("GET", "/api/runs", [this](const web::http_request& r) {
    const auto limit = limit_of(r, 100, 1000);
    if (!limit) return error_reply(400, "limit: expected an integer in [1, 1000], got '" + r.query.at("limit") + "'");
    return reply(200, frames::runs_reply(store_.list_runs(*limit)));
  });
  // GET /api/runs/<id>, /api/runs/<id>/designs/<point>/<design>[/gains?format=json|c-header].
  server_->route("GET", "/api/runs/", [this](const web::http_request& r) { return run_route(store_, r); });
  // The acceptance suites' regression trend (rig history).
  server_->route("GET", "/api/history", [this](const web::http_request& r) { return history_route(store_, r); });
  server_->route("GET", "/api/history/", [this](const web::http_request& r) { return history_route(store_, r); });
  server_->route("POST", "/api/campaigns", [this](const web::http_request& r) {
    const json body = json::parse(r.body, nullptr, false);
    if (body.is_discarded() || !body.is_object()) return error_reply(400, "body: expected a JSON object");
    try {
      if (body.value("loop", json()) == "cascade") {
        const rig::cascade_request req = rig::cascade_request::from_json(body);
        const rig::plant_facts facts = plant_facts(req.rig_id);
        for (const rig::campaign_request* stage : req.stage_requests())
          if (const std::string why = rig::refusal_on_plant(*stage, facts); !why.empty()) return error_reply(400, why);
        return reply(202, frames::campaign_accepted(start_cascade(req, /*by_user=*/true), req.rig_id));
      }
      const rig::campaign_request req = rig::campaign_request::from_json(body);
      // A request that cannot work on the plant as the bus describes it is bad
      // input (the campaign checks again before anything moves, for a rig not heard yet).
      if (const std::string why = rig::refusal_on_plant(req, plant_facts(req.rig_id)); !why.empty())
        return error_reply(400, why);
      return reply(202, frames::campaign_accepted(start_campaign(req, /*by_user=*/true), req.rig_id));
    } catch (const std::invalid_argument& e) {
      return error_reply(400, e.what());
    } catch (const std::runtime_error& e) {
      return error_reply(409, e.what());
    }
  });
  server_->on_ws_connect([] { return frames::hello(kVersion).dump(); });
  server_->on_ws_message([](const std::string& text) -> std::string {
    const json j = json::parse(text, nullptr, false);
    const std::string type = j.is_object() ? j.value("type", "") : "";
    return frames::ws_error("type: expected \"ping\", got \"" + type + "\"").dump();
  });
}

backend::~backend() { stop(); }

void backend::start() {
  server_->start();
  bus_thread_ = std::thread([this] { listen_bus(); });
}

unsigned short backend::port() const { return server_->port(); }

void backend::stop() {
  if (stop_.exchange(true)) return;
  {
    std::lock_guard lock(mutex_);
    for (auto& [rig, control] : controls_) control->stop.store(true);
  }
  join_campaigns();
  if (bus_thread_.joinable()) bus_thread_.join();
  server_->stop();
}

void backend::broadcast(json frame) {
  stamper_.broadcast(std::move(frame), [this](std::string text) { server_->broadcast(std::move(text)); });
}

std::string backend::start_campaign(const rig::campaign_request& request, bool by_user) {
  return start_job(request.rig_id, by_user, [this, request](const std::string& id, const rig::campaign_observer& obs,
                                                            const std::atomic<bool>& stop) {
    const auto out = rig::run_campaign(request, options_.lcm_url, &store_, obs, stop, id);
    return out.status + (out.error.empty() ? "" : ": " + out.error);
  });
}

std::string backend::start_cascade(const rig::cascade_request& request, bool by_user) {
  return start_job(request.rig_id, by_user, [this, request](const std::string& id, const rig::campaign_observer& obs,
                                                            const std::atomic<bool>& stop) {
    store_.add_cascade(id, request.to_json());  // rig tune --resume continues it from the store
    const auto out = rig::run_cascade(request, options_.lcm_url, &store_, obs, stop, {}, id);
    store_.finish_cascade(id, out.status);
    std::string chosen;
    for (const auto& st : out.stages)
      if (st.chosen)
        chosen += fmt::format("{}{} K_p {:.4g} K_i {:.4g}", chosen.empty() ? "" : ", ", st.key(out.stages),
                              st.chosen->design.gains.kp, st.chosen->design.gains.ki);
    return out.status + (out.error.empty() ? "" : ": " + out.error) + (chosen.empty() ? "" : " (" + chosen + ")");
  });
}

std::string backend::start_job(const std::string& rig_id, bool by_user, campaign_job job) {
  std::unique_lock lock(mutex_);
  if (stop_.load()) throw std::runtime_error("server: stopping");
  // A user's campaign takes the rig from the demo's at once: the demo's is
  // stopped, and the user's campaign thread (not the server's I/O thread that
  // asked) waits for it to end, de-energised, before it starts.
  std::shared_ptr<campaign_control> yielding;
  std::thread yielding_thread;
  if (by_user) {
    // Before the yield: rig demo, seeing its campaign end, must not take the rig down or start another.
    note_user_action(rig_id);
    const auto it = controls_.find(rig_id);
    if (running_[rig_id] && it != controls_.end() && !it->second->by_user) {
      yielding = it->second;
      yielding->stop_for("yielded to a campaign started from the dashboard");
      spdlog::info("campaign {} on {} yields to a user's", yielding->campaign_id, rig_id);
      yielding_thread = std::move(campaigns_[rig_id]);
    }
  }
  if (running_[rig_id] && !yielding)
    throw std::runtime_error("rig_id: a campaign is already running on rig '" + rig_id + "'");
  if (estopped_[rig_id] && !by_user)
    throw std::runtime_error("rig_id: rig '" + rig_id +
                             "' was stopped by the emergency stop; a campaign started from the page releases it");
  estopped_[rig_id] = false;
  disarms_.erase(rig_id);  // its re-sends would disarm this campaign's test
  if (auto it = campaigns_.find(rig_id); it != campaigns_.end() && it->second.joinable()) it->second.join();
  const std::string id = rig::new_campaign_id();
  auto control = std::make_shared<campaign_control>();
  control->campaign_id = id;
  control->rig_id = rig_id;
  control->by_user = by_user;
  controls_[rig_id] = control;
  running_[rig_id] = true;
  campaigns_[rig_id] = std::thread([this, rig_id, id, control, job = std::move(job),
                                    yielding_thread = std::move(yielding_thread)]() mutable {
    if (yielding_thread.joinable()) yielding_thread.join();  // the demo's campaign, ended and de-energised
    rig::campaign_observer obs;  // events and scope reach the browsers through the bus listener
    obs.stop_reason = [control] { return control->stop_reason(); };
    // A job that throws (the store refused a write: busy past its timeout, a
    // full disk) ends with its reason; it must not take the server with it.
    // The campaign's own exits have de-energised the rig by then.
    std::string result;
    try {
      result = job(id, obs, control->stop);
    } catch (const std::exception& e) {
      result = std::string("failed: ") + e.what();
    }
    if (result.rfind("finished", 0) == 0)
      spdlog::info("campaign {} on {} {}", id, rig_id, result);
    else
      spdlog::warn("campaign {} on {} {}", id, rig_id, result);
    std::lock_guard l(mutex_);
    // A campaign that yielded leaves the rig to the one that took it over.
    if (controls_[rig_id] == control) {
      controls_.erase(rig_id);
      running_[rig_id] = false;
    }
    if (control->by_user) note_user_action(rig_id);  // the demo's hold counts from the end of a user's campaign
    campaign_ended_.notify_all();
  });
  return id;
}

void backend::publish_command(const std::string& rig_id, const ctrl_command_t& c) {
  std::lock_guard lock(publish_mutex_);
  publisher_->publish(bus::channel(rig_id, bus::channel_name::kCtrlCommand), c);
}

disarm_outcome backend::disarm(const std::string& rig_id, const std::string& by) {
  using std::chrono::steady_clock;
  disarm_outcome out;
  out.rig_id = rig_id;
  // The controller first, at once: MODE_DISABLED at its next step boundary. Valid
  // limits (the controller refuses a command with none, even to disable).
  ctrl_command_t off{};
  off.mode = ctrl_command_t::MODE_DISABLED;
  off.current_limit_a = 1.0;
  off.voltage_limit_v = 1.0;
  off.utime = realtime::wall_utime();
  {
    std::lock_guard lock(mutex_);
    off.request_id = ++next_disarm_request_;
    // The campaign stops renewing its lease within its 10 ms poll; a renewal
    // already on its way could re-arm the controller (a renewal of a superseded
    // command is a new command to it), so the MODE_DISABLED is re-sent for a
    // while (resend_disarms(), from the bus thread) and disarms it again.
    disarms_[rig_id] = {off, steady_clock::now() + duration_cast<steady_clock::duration>(duration<double>(kDisarmResendS)),
                        false, 0};
    estopped_[rig_id] = true;
    note_user_action(rig_id);
    if (const auto it = controls_.find(rig_id); it != controls_.end()) {
      it->second->stop_for("emergency stop", /*overrides=*/true);
      out.campaign_id = it->second->campaign_id;
    }
  }
  publish_command(rig_id, off);
  out.request_id = off.request_id;
  spdlog::warn("emergency stop of rig {} by {}{}{}", rig_id, by, out.campaign_id.empty() ? "" : ", ending campaign ",
               out.campaign_id);
  plant_seen plant;
  {
    std::unique_lock lock(mutex_);
    disarm_acked_.wait_for(lock, duration<double>(kDisarmAckWaitS), [&] {
      const auto it = disarms_.find(rig_id);
      return it == disarms_.end() || it->second.command.request_id != off.request_id || it->second.acknowledged;
    });
    if (const auto it = disarms_.find(rig_id); it != disarms_.end() && it->second.command.request_id == off.request_id &&
                                                it->second.acknowledged) {
      out.acknowledged = true;
      out.effective_step = it->second.effective_step;
    }
    plant = plant_status_[rig_id];
  }
  // Then the plant, back to rest with its load off and its shaft held, after the
  // controller has disarmed: a reset clears latched faults, so a plant that holds
  // one (its inverter already off by itself) keeps it. A plant never heard gets
  // it too (it may be starting).
  if (plant.fault_flags == 0) {
    scenario_t s{};
    s.utime = realtime::wall_utime();
    s.request_id = off.request_id;
    s.reset = 1;
    s.load_connected = 0;
    s.load_resistance_ohm = 10.0;
    s.rotor_locked = 1;
    s.mode = plant.heard ? plant.mode : scenario_t::MODE_LOCKSTEP;
    s.lockstep_timeout_us = 20000;  // as every campaign sets it (rig/campaign.cpp)
    s.watchdog_timeouts = 25;
    std::lock_guard lock(publish_mutex_);
    publisher_->publish(bus::channel(rig_id, bus::channel_name::kScenario), s);
    out.plant_reset = true;
  }
  return out;
}

void backend::resend_disarms() {
  std::vector<std::pair<std::string, ctrl_command_t>> due;
  {
    std::lock_guard lock(mutex_);
    const auto now = std::chrono::steady_clock::now();
    for (auto it = disarms_.begin(); it != disarms_.end();) {
      if (now > it->second.until) {
        it = disarms_.erase(it);
        continue;
      }
      due.emplace_back(it->first, it->second.command);
      ++it;
    }
  }
  // The same request_id: answered from the controller's cache while it is in
  // force, applied again if a stray renewal superseded it.
  for (const auto& [rig, command] : due) publish_command(rig, command);
}

stop_outcome backend::stop_campaign(const std::string& campaign_id, const std::string& reason, double wait_s) {
  stop_outcome out;
  std::unique_lock lock(mutex_);
  std::shared_ptr<campaign_control> control;
  for (const auto& [rig, c] : controls_)
    // The cascade's own id, or one of its stages' (`<id>-k`, as its runs and events name it).
    if (campaign_id == c->campaign_id || campaign_id.rfind(c->campaign_id + "-", 0) == 0) control = c;
  if (!control) return out;
  control->stop_for(reason);
  note_user_action(control->rig_id);
  out.campaign_id = control->campaign_id;
  out.rig_id = control->rig_id;
  out.reason = control->stop_reason();
  spdlog::warn("campaign {} on {}: {}", out.campaign_id, out.rig_id, out.reason);
  out.ended = campaign_ended_.wait_for(lock, duration<double>(wait_s), [&] {
    const auto it = controls_.find(out.rig_id);
    return it == controls_.end() || it->second != control;
  });
  return out;
}

void backend::note_user_action(const std::string& rig_id) { user_acted_[rig_id] = steady_clock::now(); }

bool backend::user_holds(const std::string& rig_id) const {
  std::lock_guard lock(mutex_);
  if (const auto it = controls_.find(rig_id); it != controls_.end() && it->second->by_user) return true;
  const auto it = user_acted_.find(rig_id);
  return it != user_acted_.end() && steady_clock::now() - it->second < duration<double>(options_.user_hold_s);
}

bool backend::emergency_stopped(const std::string& rig_id) const {
  std::lock_guard lock(mutex_);
  const auto it = estopped_.find(rig_id);
  return it != estopped_.end() && it->second;
}

rig::plant_facts backend::plant_facts(const std::string& rig_id) const {
  std::lock_guard lock(mutex_);
  auto it = plants_.find(rig_id);
  rig::plant_facts f = it != plants_.end() ? it->second : rig::plant_facts{};
  f.rig_id = rig_id;
  return f;
}

bool backend::campaign_running(const std::string& rig_id) const {
  std::lock_guard lock(mutex_);
  auto it = running_.find(rig_id);
  return it != running_.end() && it->second;
}

void backend::join_campaigns() {
  std::map<std::string, std::thread> threads;
  {
    std::lock_guard lock(mutex_);
    threads.swap(campaigns_);
  }
  for (auto& [rig, t] : threads)
    if (t.joinable()) t.join();
}

std::optional<std::int64_t> backend::run_of_campaign(const std::string& campaign_id) {
  if (auto it = run_ids_.find(campaign_id); it != run_ids_.end()) return it->second;
  // The store's run is begun before the campaign's first event, so the newest runs
  // hold it if this store has it at all. Misses are not remembered: an "error"
  // event may come before a campaign's run exists.
  for (const auto& run : store_.list_runs(20)) {
    if (run.value("campaign_id", "") != campaign_id) continue;
    if (run_ids_.size() >= 1000) run_ids_.clear();  // bounded; refilled from the store on demand
    return run_ids_[campaign_id] = run.at("id").get<std::int64_t>();
  }
  return std::nullopt;
}

void backend::listen_bus() {
  // The loop of each test, from the controller's acknowledgement of the command
  // that started it: a test record names only that command's request id. The last
  // few per rig are enough (one test runs at a time on a rig).
  std::map<std::string, std::vector<std::pair<std::int64_t, std::int8_t>>, std::less<>> loops_by_request;
  bus::lcm_bus lcm(options_.lcm_url);
  bus::heartbeat_monitor monitor(lcm);
  auto remember_loop = [&loops_by_request](const char* channel, std::int64_t request_id, std::int8_t loop) {
    auto& recent = loops_by_request[std::string(bus::rig_id_of_channel(channel))];
    // A repeat (a lease renewal, an acknowledgement) is not a new entry, wherever it is in the list: late
    // acknowledgements of one command alternating with the next command's must not push the newest out.
    for (const auto& [request, code] : recent)
      if (request == request_id) return;
    if (recent.size() >= 8) recent.erase(recent.begin());
    recent.emplace_back(request_id, loop);
  };
  // From the command itself as well as its acknowledgement: the controller sends
  // records from its real-time thread and acknowledgements from its housekeeping
  // thread, so the first record block may arrive before the acknowledgement; the
  // command always comes before both.
  lcm.subscribe_matching<ctrl_command_t>(
      every_rig(ch::kCtrlCommand), [remember_loop](const ctrl_command_t& c, const bus::message_info& info) {
        remember_loop(info.channel, c.request_id, c.loop);
      });
  lcm.subscribe_matching<ctrl_ack_t>(
      every_rig(ch::kCtrlAck), [this, remember_loop](const ctrl_ack_t& a, const bus::message_info& info) {
        if (a.accepted) remember_loop(info.channel, a.request_id, a.applied.loop);
        // The acknowledgement of an emergency stop.
        std::lock_guard lock(mutex_);
        const auto it = disarms_.find(std::string(bus::rig_id_of_channel(info.channel)));
        if (it != disarms_.end() && it->second.command.request_id == a.request_id && a.accepted &&
            !it->second.acknowledged) {
          it->second.acknowledged = true;
          it->second.effective_step = a.effective_step;
          disarm_acked_.notify_all();
        }
      });
  lcm.subscribe_matching<tuning_event_t>(
      every_rig(ch::kEvents), [this](const tuning_event_t& e, const bus::message_info&) {
        broadcast(frames::event(e, run_of_campaign(e.campaign_id)));
      });
  lcm.subscribe_matching<plant_status_t>(
      every_rig(ch::kPlantStatus), [this](const plant_status_t& s, const bus::message_info& info) {
        {
          std::lock_guard lock(mutex_);
          plant_status_[std::string(bus::rig_id_of_channel(info.channel))] = {true, s.mode, s.fault_flags};
        }
        broadcast(frames::status(bus::rig_id_of_channel(info.channel), s));
      });
  lcm.subscribe_matching<test_record_t>(
      every_rig(ch::kTestRecord), [this, &loops_by_request](const test_record_t& r, const bus::message_info& info) {
        if (r.count < 1 || r.count > 64) return;
        const std::string_view rig_id = bus::rig_id_of_channel(info.channel);
        std::string_view loop;
        if (auto it = loops_by_request.find(rig_id); it != loops_by_request.end())
          for (const auto& [request, code] : it->second)
            if (request == r.request_id) loop = loop_name_of_code(code);
        broadcast(frames::scope(rig_id, r, loop));
      });
  lcm.subscribe_matching<ground_truth_t>(
      every_rig(ch::kGroundTruth), [this](const ground_truth_t& g, const bus::message_info& info) {
        std::lock_guard lock(mutex_);
        auto& f = plants_[std::string(bus::rig_id_of_channel(info.channel))];
        f.preset = g.preset;
        f.machine = g.machine;
        f.dc_link_v = g.dc_link_v;
      });
  auto last_rigs = steady_clock::now() - seconds(2);
  auto last_resend = steady_clock::now();
  std::size_t problems_reported = 0;
  while (!stop_.load()) {
    lcm.wait(milliseconds(20));
    const auto now = steady_clock::now();
    if (now - last_resend >= milliseconds(50)) {
      last_resend = now;
      resend_disarms();
    }
    if (now - last_rigs < seconds(1)) continue;
    last_rigs = now;
    std::vector<rig_seen> rigs;
    const std::int64_t t = realtime::wall_utime();
    {
      std::lock_guard lock(mutex_);
      for (const auto& [key, p] : monitor.peers()) {
        const double age = (t - p.last_seen_utime) * 1e-6;
        if (age > 30.0) continue;  // gone
        rig_seen seen{p.rig_id, p.role, p.contract_version, p.compatible, p.host, p.pid, p.state, age, {}};
        // The plant as its ground truth describes it (what POST /api/campaigns checks a request against).
        const auto it = plants_.find(p.rig_id);
        if (p.role == "plantsim" && it != plants_.end() && !it->second.machine.empty())
          seen.plant = rig_seen::plant_facts{it->second.preset, it->second.machine, it->second.dc_link_v};
        rigs.push_back(std::move(seen));
      }
      for (; problems_reported < monitor.problems().size(); ++problems_reported)
        spdlog::warn("{}", monitor.problems()[problems_reported]);
      rigs_ = rigs;
      // What each rig's controller says it steps (a real bench has no ground truth).
      for (const auto& [key, p] : monitor.peers())
        if (p.role == "ctrl") plants_[p.rig_id].sensors = rig::sensors_of_controller_state(p.state);
    }
    broadcast(frames::rigs(rigs));
  }
}

}  // namespace relayrig::dashboard
