#pragma once
// The JSON the dashboard reads, built in one place per shape. Every REST reply and
// /ws frame of the back end (backend.cpp) and of the browser test's fixture server
// comes out of these functions, from typed inputs (LCM messages, the heartbeat
// monitor's peers) or from the run store's JSON, which they pass through. The
// shapes are the tables of docs/web.md ("The JSON the dashboard reads"), which
// tests/dashboard/test_web_contract.cpp checks these functions' output against.
#include <nlohmann/json.hpp>

#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "relayrig/plant_status_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"

namespace relayrig::dashboard {

// The units of one tuned loop: the plant's input u and output y, the plant P = y/u
// and the PI's gains (u = K_p e + K_i ∫e). Seed 1: the current loop's u is a voltage
// and y a current; the speed loop's u is the q-axis current reference and y the
// mechanical speed. The single-channel plant is seed 1's current-loop study
// (500/(s + 250) A/V, scalar_sensors_t "A for a current loop"), so it reads V and A.
struct loop_units {
  std::string_view u, y, plant, kp, ki;
};

// The loops a campaign tunes, named as rig::campaign_request::loop, the run store and
// the dashboard name them (ctrl_command_t::LOOP_SCALAR, _CURRENT_D, _CURRENT_Q, _SPEED).
inline constexpr std::string_view kLoopNames[] = {"scalar", "current_d", "current_q", "speed"};

// Null for a name that is not one of kLoopNames.
const loop_units* units_of_loop(std::string_view loop);
// The name of a ctrl_command_t::LOOP_* code; empty for an unknown code.
std::string_view loop_name_of_code(std::int8_t code);

// A process heard on the bus (from bus::heartbeat_monitor), as /api/rigs lists it.
struct rig_seen {
  std::string rig_id;
  std::string role;
  std::int32_t contract_version = 0;
  bool compatible = false;
  std::string host;
  std::int32_t pid = 0;
  std::string state;
  double age_s = 0.0;  // [s] since its last heartbeat
  // A plant whose ground truth was heard: what a campaign request is checked against.
  struct plant_facts {
    std::string preset;
    std::string machine;     // "pmsm", "pmfsm" or "first-order"
    double dc_link_v = 0.0;  // [V] nominal DC link (0 for the first-order plant)
  };
  std::optional<plant_facts> plant;
};

// What POST /api/rigs/<id>/disarm did (dashboard::backend::disarm).
struct disarm_outcome {
  std::string rig_id;
  std::int64_t request_id = 0;                 // of the MODE_DISABLED command
  bool acknowledged = false;                   // the controller acknowledged it within the wait
  std::optional<std::int64_t> effective_step;  // the plant step from which it acts, when acknowledged
  std::string campaign_id;                     // the campaign it ended, "" for none
  bool plant_reset = false;                    // a reset scenario went to the plant (not to one holding a fault)
};

// What POST /api/campaigns/<id>/stop did (dashboard::backend::stop_campaign).
struct stop_outcome {
  std::string campaign_id;  // the running campaign stopped ("" for none); a cascade's own id for a stage's
  std::string rig_id;
  std::string reason;       // its outcome's error
  bool ended = false;       // it had ended (de-energised) within the wait
};

namespace frames {

// ---- /ws frames (server → browser)
nlohmann::json hello(std::string_view version);
nlohmann::json rigs(const std::vector<rig_seen>& rigs);
nlohmann::json status(std::string_view rig_id, const plant_status_t& s);
// One block of a test record. `loop` is the loop the test runs on (a name of
// kLoopNames, from the controller's acknowledgement of the command that started the
// test); empty when the back end did not hear that acknowledgement: then `loop` and
// `units` are null. Throws std::invalid_argument for a count outside 1..64.
nlohmann::json scope(std::string_view rig_id, const test_record_t& r, std::string_view loop);
// `run_id`: the run of the dashboard's store that the event's campaign is, if any.
nlohmann::json event(const tuning_event_t& e, std::optional<std::int64_t> run_id);
// The back end's answer to a /ws message it does not understand.
nlohmann::json ws_error(std::string_view what);

// The stamp every broadcast frame (rigs, status, scope, event) carries, added as it
// is broadcast: `seq` numbers one server's broadcasts from 1 in the order they go
// out, so a gap a client sees is that many frames dropped on the way to it (its
// queue was full); `t_wall_us` is the wall clock (CLOCK_REALTIME, µs) at that moment,
// so a client on the same clock reads each frame's lag. Thread-safe: stamping and
// handing the text to the web server happen under one lock, so the web server's
// queues hold the frames in `seq` order.
class broadcast_stamper {
 public:
  // Stamps `frame` with the next seq and the time now, serialises it and calls
  // send(text) under the lock. Returns the seq given.
  template <class Send>
  std::uint64_t broadcast(nlohmann::json frame, Send&& send) {
    std::lock_guard lock(mutex_);
    const std::uint64_t seq = ++last_seq_;
    send(stamp(std::move(frame), seq).dump());
    return seq;
  }
  // The frame with "seq" and "t_wall_us" (now) added.
  static nlohmann::json stamp(nlohmann::json frame, std::uint64_t seq);

 private:
  std::mutex mutex_;
  std::uint64_t last_seq_ = 0;
};

// ---- REST replies (errors are web::json_error's {"error": "..."})
nlohmann::json health(std::string_view version, std::int32_t contract_version);
nlohmann::json rigs_reply(const std::vector<rig_seen>& rigs);
// The store's list_runs() as GET /api/runs returns it.
nlohmann::json runs_reply(nlohmann::json store_runs);
// The store's run_details() as GET /api/runs/<id> returns it: the first designed
// point's Bode and step curves and the summary's true Nyquist curve lifted to the
// top (they are plots of the run), and the units of the run's loop.
nlohmann::json run_reply(nlohmann::json store_details);
nlohmann::json campaign_accepted(std::string_view campaign_id, std::string_view rig_id);
nlohmann::json disarm_reply(const disarm_outcome& d);
nlohmann::json stop_reply(const stop_outcome& s);
// The store's list_audit() as GET /api/audit returns it.
nlohmann::json audit_reply(nlohmann::json store_audit);

}  // namespace frames
}  // namespace relayrig::dashboard
