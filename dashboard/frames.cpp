#include "dashboard/frames.hpp"

#include <stdexcept>

#include "realtime/clock.hpp"
#include "relayrig/ctrl_command_t.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;

constexpr loop_units kCurrentLoop{"V", "A", "A/V", "V/A", "V/(A·s)"};
constexpr loop_units kSpeedLoop{"A", "rad/s", "(rad/s)/A", "A·s/rad", "A/rad"};

json units_json(const loop_units& u) {
  return {{"u", u.u}, {"y", u.y}, {"plant", u.plant}, {"kp", u.kp}, {"ki", u.ki}};
}

json rig_json(const rig_seen& r) {
  json j{{"rig_id", r.rig_id}, {"role", r.role}, {"contract_version", r.contract_version},
         {"compatible", r.compatible}, {"host", r.host}, {"pid", r.pid}, {"state", r.state}, {"age_s", r.age_s}};
  if (r.plant)
    j["plant"] = {{"preset", r.plant->preset}, {"machine", r.plant->machine}, {"dc_link_v", r.plant->dc_link_v}};
  return j;
}

json rigs_json(const std::vector<rig_seen>& rigs) {
  json out = json::array();
  for (const auto& r : rigs) out.push_back(rig_json(r));
  return out;
}

}  // namespace

const loop_units* units_of_loop(std::string_view loop) {
  if (loop == "scalar" || loop == "current_d" || loop == "current_q") return &kCurrentLoop;
  if (loop == "speed") return &kSpeedLoop;
  return nullptr;
}

std::string_view loop_name_of_code(std::int8_t code) {
  switch (code) {
    case ctrl_command_t::LOOP_SCALAR: return "scalar";
    case ctrl_command_t::LOOP_CURRENT_D: return "current_d";
    case ctrl_command_t::LOOP_CURRENT_Q: return "current_q";
    case ctrl_command_t::LOOP_SPEED: return "speed";
    default: return {};
  }
}

namespace frames {

json hello(std::string_view version) { return {{"type", "hello"}, {"version", version}}; }

json rigs(const std::vector<rig_seen>& rigs) { return {{"type", "rigs"}, {"rigs", rigs_json(rigs)}}; }

json status(std::string_view rig_id, const plant_status_t& s) {
  return {{"type", "status"},
          {"rig_id", rig_id},
          {"preset", s.preset},
          {"step", s.step},
          {"time_s", s.time_s},
          {"fault_flags", s.fault_flags},
          {"trip_cause", s.trip_cause},
          {"lockstep_timeouts", s.lockstep_timeouts},
          {"retransmits", s.retransmits},
          {"speed_rad_s", s.speed_rad_s},
          {"inverter_enabled", s.inverter_enabled != 0}};
}

json scope(std::string_view rig_id, const test_record_t& r, std::string_view loop) {
  if (r.count < 1 || r.count > 64)
    throw std::invalid_argument("test_record_t.count: expected 1..64, got " + std::to_string(r.count));
  const auto n = static_cast<std::size_t>(r.count);
  auto column = [n](const double* v) { return std::vector<double>(v, v + n); };
  // The relay switches on e = r - y (seed 1 Fig. 5), so its input is in y's unit;
  // its output, like the commanded plant input, in u's.
  const loop_units* u = units_of_loop(loop);
  return {{"type", "scope"},
          {"rig_id", rig_id},
          {"loop", u ? json(loop) : json(nullptr)},
          {"first_step", r.first_step},
          {"sample_time_s", r.sample_time_s},
          {"units", u ? json{{"relay_output", u->u}, {"relay_input", u->y}, {"loop_input", u->u}, {"loop_output", u->y}}
                      : json(nullptr)},
          {"channels",
           {{"relay_output", column(r.relay_output)},
            {"relay_input", column(r.relay_input)},
            {"loop_input", column(r.loop_input)},
            {"loop_output", column(r.loop_output)}}}};
}

json event(const tuning_event_t& e, std::optional<std::int64_t> run_id) {
  json payload = json::parse(e.payload_json, nullptr, false);
  if (!payload.is_object()) payload = json{{"unparsed", e.payload_json}};
  return {{"type", "event"},
          {"campaign_id", e.campaign_id},
          {"run_id", run_id ? json(*run_id) : json(nullptr)},
          {"point_index", e.point_index >= 0 ? json(e.point_index) : json(nullptr)},  // -1: the campaign itself
          {"kind", e.kind},
          {"payload", payload}};
}

json ws_error(std::string_view what) { return {{"type", "error"}, {"error", what}}; }

json broadcast_stamper::stamp(json frame, std::uint64_t seq) {
  frame["seq"] = seq;
  frame["t_wall_us"] = realtime::wall_utime();
  return frame;
}

json health(std::string_view version, std::int32_t contract_version) {
  return {{"ok", true}, {"version", version}, {"contract_version", contract_version}};
}

json rigs_reply(const std::vector<rig_seen>& rigs) { return {{"rigs", rigs_json(rigs)}}; }

json runs_reply(json store_runs) { return {{"runs", std::move(store_runs)}}; }

json run_reply(json d) {
  json summary = d.value("summary", json(nullptr));
  json out{{"run", d.at("run")},
           {"request", d.value("request", json(nullptr))},
           {"truth_nyquist", nullptr},
           {"bode", nullptr},
           {"step", nullptr},
           {"points", d.value("points", json::array())}};
  if (summary.is_object() && summary.contains("truth_nyquist")) {
    out["truth_nyquist"] = summary["truth_nyquist"];
    summary.erase("truth_nyquist");
  }
  out["summary"] = summary;
  const loop_units* u = units_of_loop(out["run"].value("loop", ""));
  out["units"] = u ? units_json(*u) : json(nullptr);
  // The first point with curves (the first design of the first identified point) is the run's Bode and step plot.
  for (auto& p : out["points"]) {
    if (!p.is_object()) continue;
    if (out["bode"].is_null() && p.contains("bode")) {
      out["bode"] = p["bode"];
      out["step"] = p.value("step", json(nullptr));
    }
    p.erase("bode");
    p.erase("step");
  }
  return out;
}

json campaign_accepted(std::string_view campaign_id, std::string_view rig_id) {
  return {{"campaign_id", campaign_id}, {"rig_id", rig_id}};
}

json disarm_reply(const disarm_outcome& d) {
  return {{"rig_id", d.rig_id},
          {"request_id", d.request_id},
          {"acknowledged", d.acknowledged},
          {"effective_step", d.effective_step ? json(*d.effective_step) : json(nullptr)},
          {"campaign_id", d.campaign_id.empty() ? json(nullptr) : json(d.campaign_id)},
          {"plant_reset", d.plant_reset}};
}

json stop_reply(const stop_outcome& s) {
  return {{"campaign_id", s.campaign_id}, {"rig_id", s.rig_id}, {"reason", s.reason}, {"ended", s.ended}};
}

json audit_reply(json store_audit) { return {{"audit", std::move(store_audit)}}; }

}  // namespace frames
}  // namespace relayrig::dashboard
