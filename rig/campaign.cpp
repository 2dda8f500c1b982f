#include "rig/campaign.hpp"

#include <algorithm>
#include <chrono>
#include <thread>
#include <memory>
#include <cstdio>
#include <cmath>
#include <map>
#include <set>
#include <numbers>
#include <random>
#include <sstream>

#include <fmt/core.h>

#include "bus/contract.hpp"
#include "control/delay_line.hpp"
#include "firmware/config.hpp"
#include "bus/lcm_bus.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/heartbeat_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"
#include "rig/campaign_json.hpp"
#include "rig/campaign_results.hpp"
#include "rig/experiment_checks.hpp"
#include "rig/preparation.hpp"
#include "rig/relay_point.hpp"
#include "rig/rig_link.hpp"
#include "rig/step_metrics.hpp"
#include "tuner/closed_loop.hpp"
#include "tuner/discrete_plant.hpp"
#include "tuner/nyquist_design.hpp"
#include "tuner/pole_placement.hpp"
#include "tuner/relay_analysis.hpp"
#include "tuner/smith.hpp"
#include "tuner/smith_loop.hpp"
#include "tuner/speed_loop_model.hpp"
#include "realtime/clock.hpp"

namespace relayrig::rig {
namespace {

using json = nlohmann::json;
using namespace std::chrono;
using link_detail::seconds_text;
using link_detail::text;

// What was lost on the bus during a campaign, for its output.
struct loss_count {
  int tests_repeated = 0;
  int record_gaps = 0;
  std::int64_t samples_lost = 0;
  json to_json() const {
    return {{"tests_repeated", tests_repeated},
            {"record_gaps", record_gaps},
            {"samples_lost", samples_lost},
            {"blocks_lost", (samples_lost + 63) / 64}};
  }
};

// A speed-loop request without an operating speed (run_campaign takes typed
// requests too, not only parsed ones).
std::string speed_request_refusal(const campaign_request& r) {
  if (r.loop != "speed") return {};
  if (!std::isfinite(r.speed_rad_s) || !(r.speed_rad_s > 0.0))
    return "speed_rad_s: the speed loop's relay runs about an operating speed: expected a value > 0 [rad/s], got " +
           text(r.speed_rad_s);
  return {};
}

// Seed 2's Smith predictor on the speed loop (run_campaign takes typed requests too).
std::string smith_request_refusal(const campaign_request& r) {
  if (r.smith.empty() || r.loop != "speed") return {};
  return "smith: the Smith predictor is not for the speed loop: its plant is an integrator (J s + B, a fitted pole "
         "p near 0), and a predictor's model of an integrator, run open loop, leaves a steady speed error under any "
         "load torque that the PI cannot remove; expected no \"smith\" entries for loop \"speed\" (use lambert_w)";
}

// Seed 1 step 5's request ("delay_search": {"bandwidth_hz"}) on a request whose
// delays and margins are parsed: the search designs at one phase margin, over
// the whole samples between the shortest and the longest delay.
double delay_search_target(const json& v, const campaign_request& r) {
  if (!v.is_object()) throw std::invalid_argument("delay_search: expected {\"bandwidth_hz\": ...}, got " + v.dump());
  for (const auto& [key, value] : v.items())
    if (key != "bandwidth_hz") throw std::invalid_argument("delay_search." + key + ": unknown field");
  const json bw = v.value("bandwidth_hz", json());
  if (!bw.is_number() || !std::isfinite(bw.get<double>()) || !(bw.get<double>() > 0.0) || bw.get<double>() > 1e6)
    throw std::invalid_argument("delay_search.bandwidth_hz: expected a target -3 dB bandwidth in (0, 1e6] Hz, got " +
                                (bw.is_null() ? std::string("nothing") : bw.dump()));
  if (r.phase_margins_deg.size() != 1)
    throw std::invalid_argument("phase_margins_deg: the delay search (seed 1 step 5) designs at one phase margin: "
                                "expected exactly one, got " + json(r.phase_margins_deg).dump());
  const auto [lo, hi] = std::minmax_element(r.delays_samples.begin(), r.delays_samples.end());
  if (*lo == *hi)
    throw std::invalid_argument("delays_samples: the delay search bisects over the whole samples in [min, max]: "
                                "expected two different delays, got " + json(r.delays_samples).dump());
  return bw.get<double>();
}

}  // namespace

campaign_request campaign_request::from_json(const json& j) {
  if (!j.is_object()) throw std::invalid_argument("request: expected a JSON object");
  static const char* known[] = {"rig_id", "loop", "delays_samples", "phase_margins_deg", "relay_amplitude",
                                "relay_bias", "filter_tc_s", "estimator", "record_samples", "current_limit_a",
                                "voltage_limit_v", "validate", "step_amplitude", "validation_samples",
                                "experiment_timeout_s", "inner_kp", "inner_ki", "speed_rad_s", "load_connected",
                                "preset", "lambert_w", "smith", "relay_target_amplitude", "delay_search"};
  for (const auto& [key, value] : j.items()) {
    bool ok = false;
    for (const char* k : known) ok = ok || key == k;
    if (!ok) throw std::invalid_argument(key + ": unknown field");
  }
  campaign_request r;
  auto number = [&](const char* field, double& out, double lo, double hi, bool lo_open) {
    if (!j.contains(field)) return;
    const auto& v = j.at(field);
    if (!v.is_number()) throw std::invalid_argument(std::string(field) + ": expected a number, got " + v.dump());
    const double x = v.get<double>();
    if (!std::isfinite(x) || (lo_open ? x <= lo : x < lo) || x > hi)
      throw std::invalid_argument(std::string(field) + ": expected a value in " + (lo_open ? "(" : "[") + text(lo) +
                                  ", " + text(hi) + "], got " + v.dump());
    out = x;
  };
  auto integer = [&](const char* field, int& out, int lo, int hi) {
    if (!j.contains(field)) return;
    const auto& v = j.at(field);
    if (!v.is_number_integer() || v.get<long long>() < lo || v.get<long long>() > hi)
      throw std::invalid_argument(std::string(field) + ": expected an integer in [" + std::to_string(lo) + ", " +
                                  std::to_string(hi) + "], got " + v.dump());
    out = v.get<int>();
  };
  if (!j.contains("rig_id") || !j.at("rig_id").is_string())
    throw std::invalid_argument("rig_id: expected a string");
  r.rig_id = j.at("rig_id").get<std::string>();
  if (!bus::valid_rig_id(r.rig_id))
    throw std::invalid_argument("rig_id: " + bus::rig_id_expectation(r.rig_id));
  if (j.contains("loop")) {
    const auto& v = j.at("loop");
    const std::string l = v.is_string() ? v.get<std::string>() : "";
    if (l != "scalar" && l != "current_d" && l != "current_q" && l != "speed")
      throw std::invalid_argument("loop: expected scalar, current_d, current_q or speed, got " + v.dump());
    r.loop = l;
  }
  if (j.contains("delays_samples")) {
    const auto& v = j.at("delays_samples");
    if (!v.is_array() || v.empty() || v.size() > 64)
      throw std::invalid_argument("delays_samples: expected an array of 1..64 whole sample counts, got " + v.dump());
    r.delays_samples.clear();
    for (const auto& d : v) {
      if (!d.is_number_integer() || d.get<long long>() < 0 || d.get<long long>() > control::kMaxDelaySamples)
        throw std::invalid_argument("delays_samples: expected whole samples in [0, " +
                                    std::to_string(control::kMaxDelaySamples) + "], got " + d.dump());
      r.delays_samples.push_back(d.get<int>());
    }
  }
  if (j.contains("phase_margins_deg")) {
    const auto& v = j.at("phase_margins_deg");
    if (!v.is_array() || v.empty() || v.size() > 64)
      throw std::invalid_argument("phase_margins_deg: expected an array of 1..64 angles, got " + v.dump());
    r.phase_margins_deg.clear();
    for (const auto& d : v) {
      if (!d.is_number() || !(d.get<double>() > 0.0) || !(d.get<double>() < 90.0))
        throw std::invalid_argument("phase_margins_deg: expected degrees in (0, 90), got " + d.dump());
      r.phase_margins_deg.push_back(d.get<double>());
    }
  }
  number("relay_amplitude", r.relay_amplitude, 0.0, 1e6, true);
  number("relay_bias", r.relay_bias, -1e6, 1e6, false);
  if (j.contains("relay_target_amplitude")) {
    double a = 0.0;
    number("relay_target_amplitude", a, 0.0, 1e6, true);
    r.relay_target_amplitude = a;
  }
  if (j.contains("filter_tc_s")) {
    double tf = 0.0;
    number("filter_tc_s", tf, 0.0, 10.0, false);
    r.filter_tc_s = tf;
  }
  if (j.contains("estimator")) {
    const auto& v = j.at("estimator");
    if (!v.is_string() || (v.get<std::string>() != "fourier" && v.get<std::string>() != "df"))
      throw std::invalid_argument("estimator: expected \"fourier\" or \"df\", got " + v.dump());
    r.estimator = v.get<std::string>();
  }
  integer("record_samples", r.record_samples, 256, 1'000'000);
  number("current_limit_a", r.current_limit_a, 0.0, 1e4, true);
  number("voltage_limit_v", r.voltage_limit_v, 0.0, 1e5, true);
  if (j.contains("validate")) {
    if (!j.at("validate").is_boolean()) throw std::invalid_argument("validate: expected true or false, got " + j.at("validate").dump());
    r.validate = j.at("validate").get<bool>();
  }
  number("step_amplitude", r.step_amplitude, -1e6, 1e6, false);
  if (r.step_amplitude == 0.0) throw std::invalid_argument("step_amplitude: expected a non-zero step");
  integer("validation_samples", r.validation_samples, 64, 1'000'000);
  number("experiment_timeout_s", r.experiment_timeout_s, 0.0, 3600.0, true);
  number("inner_kp", r.inner_kp, 0.0, 1e6, false);
  number("inner_ki", r.inner_ki, 0.0, 1e9, false);
  if (j.contains("speed_rad_s")) {
    const auto& v = j.at("speed_rad_s");
    if (!v.is_number() || !std::isfinite(v.get<double>()) || !(v.get<double>() > 0.0) || v.get<double>() > 1e5)
      throw std::invalid_argument("speed_rad_s: expected an operating speed in (0, 1e5] rad/s, got " + v.dump());
    r.speed_rad_s = v.get<double>();
  }
  if (j.contains("load_connected")) {
    if (!j.at("load_connected").is_boolean())
      throw std::invalid_argument("load_connected: expected true or false, got " + j.at("load_connected").dump());
    r.load_connected = j.at("load_connected").get<bool>();
    if (r.load_connected && r.loop != "speed")
      throw std::invalid_argument("load_connected: the load machine matters to the speed loop only (the current loops "
                                  "run with the rotor locked): expected false for loop \"" + r.loop + "\", got true");
  }
  if (j.contains("preset")) {
    const auto& v = j.at("preset");
    if (!v.is_string() || v.get<std::string>().empty() || v.get<std::string>().size() > 64)
      throw std::invalid_argument("preset: expected a plantsim preset name, got " + v.dump());
    r.preset = v.get<std::string>();
  }
  // Seed 2's designs: "lambert_w" and "smith" take the same entries.
  auto seed2_specs = [&](const std::string& field, std::vector<pole_placement_spec>& specs) {
    if (!j.contains(field)) return;
    const auto& v = j.at(field);
    if (!v.is_array() || v.size() > 16)
      throw std::invalid_argument(field + ": expected an array of at most 16 {\"zeta\", \"omega_n_rad_s\" or "
                                  "\"omega_n_dead_time\"}, got " + v.dump());
    for (std::size_t i = 0; i < v.size(); ++i) {
      const auto& e = v[i];
      const std::string at = field + "[" + std::to_string(i) + "]";
      if (!e.is_object()) throw std::invalid_argument(at + ": expected an object, got " + e.dump());
      for (const auto& [key, value] : e.items())
        if (key != "zeta" && key != "omega_n_rad_s" && key != "omega_n_dead_time")
          throw std::invalid_argument(at + "." + key + ": unknown field");
      auto positive = [&](const char* field, double hi) -> std::optional<double> {
        if (!e.contains(field)) return std::nullopt;
        const auto& x = e.at(field);
        if (!x.is_number() || !std::isfinite(x.get<double>()) || !(x.get<double>() > 0.0) || x.get<double>() > hi)
          throw std::invalid_argument(at + "." + field + ": expected a value in (0, " + text(hi) + "], got " + x.dump());
        return x.get<double>();
      };
      pole_placement_spec spec;
      const auto zeta = positive("zeta", 10.0);
      if (!zeta) throw std::invalid_argument(at + ".zeta: expected the damping ratio of the dominant poles, got none");
      spec.zeta = *zeta;
      spec.omega_n_rad_s = positive("omega_n_rad_s", 1e7);
      spec.omega_n_dead_time = positive("omega_n_dead_time", 10.0);
      if (spec.omega_n_rad_s.has_value() == spec.omega_n_dead_time.has_value())
        throw std::invalid_argument(at + ": expected one of omega_n_rad_s [rad/s] or omega_n_dead_time (omega_n h on "
                                    "the fitted dead time h), got " + e.dump());
      specs.push_back(spec);
    }
  };
  seed2_specs("lambert_w", r.lambert_w);
  seed2_specs("smith", r.smith);
  if (const std::string why = smith_request_refusal(r); !why.empty()) throw std::invalid_argument(why);
  if (j.contains("delay_search")) r.delay_search_bandwidth_hz = delay_search_target(j.at("delay_search"), r);
  // The speed loop's step is, unless asked for, the largest the limits allow
  // (kSpeedStepKickShare); a step asked for is bounded by them too.
  if (r.loop == "speed" && !j.contains("step_amplitude")) r.step_amplitude = 1e6;
  // A relay beyond the loop's own limit is clamped by the controller: its point
  // would describe the clamp, not the plant (the plant's own limits, e.g. the
  // inverter's linear range, are checked against the plant: refusal_on_plant).
  const bool current_loop = r.loop == "current_d" || r.loop == "current_q";
  const double relay_peak = r.relay_amplitude + std::abs(r.relay_bias);
  if (current_loop && relay_peak > r.voltage_limit_v)
    throw std::invalid_argument("relay_amplitude: expected relay_amplitude + |relay_bias| <= voltage_limit_v = " +
                                text(r.voltage_limit_v) + " V (the controller clamps above it), got " + text(relay_peak));
  if (r.loop == "speed" && relay_peak > r.current_limit_a)
    throw std::invalid_argument("relay_amplitude: expected relay_amplitude + |relay_bias| <= current_limit_a = " +
                                text(r.current_limit_a) + " A (the controller clamps above it), got " + text(relay_peak));
  if (r.loop == "speed" && !(r.inner_kp > 0.0))
    throw std::invalid_argument("inner_kp: the speed loop is tuned with the current loop closed: expected the current "
                                "loop's K_p > 0 (tune loop current_q first)");
  if (const std::string why = speed_request_refusal(r); !why.empty()) throw std::invalid_argument(why);
  return r;
}

json campaign_request::to_json() const {
  json j{{"rig_id", rig_id},
          {"loop", loop},
          {"delays_samples", delays_samples},
          {"phase_margins_deg", phase_margins_deg},
          {"relay_amplitude", relay_amplitude},
          {"relay_bias", relay_bias},
          {"estimator", estimator},
          {"record_samples", record_samples},
          {"current_limit_a", current_limit_a},
          {"voltage_limit_v", voltage_limit_v},
          {"validate", validate},
          {"step_amplitude", step_amplitude},
          {"validation_samples", validation_samples},
          {"experiment_timeout_s", experiment_timeout_s},
          {"inner_kp", inner_kp},
          {"inner_ki", inner_ki}};
  if (speed_rad_s > 0.0) j["speed_rad_s"] = speed_rad_s;
  if (loop == "speed") j["load_connected"] = load_connected;
  if (!preset.empty()) j["preset"] = preset;
  if (filter_tc_s) j["filter_tc_s"] = *filter_tc_s;
  if (relay_target_amplitude) j["relay_target_amplitude"] = *relay_target_amplitude;
  if (delay_search_bandwidth_hz) j["delay_search"] = {{"bandwidth_hz", *delay_search_bandwidth_hz}};
  for (const auto& [field, specs] : {std::pair<const char*, const std::vector<pole_placement_spec>*>{"lambert_w", &lambert_w},
                                      {"smith", &smith}}) {
    if (specs->empty()) continue;
    j[field] = json::array();
    for (const auto& spec : *specs) j[field].push_back(spec.to_json());
  }
  return j;
}

json pole_placement_spec::to_json() const {
  json j{{"zeta", zeta}};
  if (omega_n_rad_s) j["omega_n_rad_s"] = *omega_n_rad_s;
  if (omega_n_dead_time) j["omega_n_dead_time"] = *omega_n_dead_time;
  return j;
}

std::string new_campaign_id() {
  std::ostringstream id;
  id << "c-" << std::hex << (realtime::wall_utime() & 0xffffffffffLL);
  return id.str();
}

namespace {

// A message as the store keeps it beside a test record: its LCM encoding in hex.
template <class Msg>
std::string hex_message(const Msg& m) {
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(m.getEncodedSize()));
  m.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out;
  out.reserve(2 * bytes.size());
  for (const std::uint8_t b : bytes) out += {kDigits[b >> 4], kDigits[b & 15]};
  return out;
}

template <class Msg>
bool decode_hex_message(const json& text, Msg& out) {
  if (!text.is_string()) return false;
  const std::string& s = text.get_ref<const std::string&>();
  if (s.size() % 2) return false;
  std::vector<std::uint8_t> bytes(s.size() / 2);
  auto nibble = [](char c) {
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
  };
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    const int hi = nibble(s[2 * i]), lo = nibble(s[2 * i + 1]);
    if (hi < 0 || lo < 0) return false;
    bytes[i] = static_cast<std::uint8_t>(hi << 4 | lo);
  }
  return bus::decode(bytes.data(), bytes.size(), out) == bus::decode_status::ok;
}

// What the rig said while a relay test ran (identify_relay_test's inputs
// beside the record), kept with the record so that a resumed run analyses it
// as the live run did.
json test_messages_json(const ctrl_ack_t& ack, const std::optional<ground_truth_t>& truth, const plant_status_t* status) {
  return {{"ack", hex_message(ack)},
          {"truth", truth ? json(hex_message(*truth)) : json(nullptr)},
          {"status", status ? json(hex_message(*status)) : json(nullptr)}};
}

// A stored test record's columns as the analysis takes them.
tuner::relay_record record_from_json(const json& r) {
  tuner::relay_record rec;
  auto column = [&](const char* key, std::vector<double>& to) {
    if (r.contains(key)) to = r.at(key).get<std::vector<double>>();
  };
  column("relay_output", rec.relay_output);
  column("relay_input", rec.relay_input);
  column("loop_input", rec.plant_input);
  column("loop_output", rec.plant_output);
  return rec;
}

}  // namespace

campaign_resume campaign_resume::from_store(const store::run_store& store, std::int64_t run_id) {
  const auto details = store.run_details(run_id);
  const std::string id = std::to_string(run_id);
  if (!details) throw std::invalid_argument("--resume: no run " + id + " in the store");
  const json& run = details->at("run");
  campaign_resume r;
  r.run_id = run_id;
  r.campaign_id = run.at("campaign_id").get<std::string>();
  r.plant = run.at("plant").get<std::string>();
  for (auto& kept : store.records_of(run_id)) r.records[{kept.index, kept.kind}] = std::move(kept.record);
  return r;
}

const json* campaign_resume::record(int index, const std::string& kind) const {
  const auto it = records.find({index, kind});
  return it == records.end() || !it->second.is_object() ? nullptr : &it->second;
}

namespace {

// The campaign engine's runner on the bus (tuner/campaign.hpp, "experiment-
// runner seam"): each relay test and each validation step is a test on the
// rig from rest; the truth comes from the plant's ground truth and the
// controller's acknowledged settings.
class bus_relay_runner {
 public:
  using point = bus_relay_point;
  using validation = step_validation;

  struct context {
    const campaign_request& request;
    rig_link& link;
    store::run_store* store;
    std::int64_t run_id;
    double sample_time_s;      // of the tested loop
    double current_sample_time_s;
    double filter_tc_s;
    // Runs one test from rest and returns its record (see run_campaign).
    std::function<tuner::relay_record(const ctrl_command_t&, int index, int& retries, const ctrl_command_t* settle,
                                      std::int64_t settle_steps)>
        run_test;
    std::function<ctrl_command_t()> base_command;
    const ctrl_ack_t& test_ack;  // the acknowledgement of the last test: the settings it ran with
    const campaign_resume* resume;  // null, or the records of the run this one continues
    int& tests_replayed;
    // A replayed test resets the plant as its run did, once per try, and runs
    // nothing: the plant numbers its experiments and draws each one's noise by
    // that number (plantsim/executive.cpp), so the tests after it see the noise
    // of the uninterrupted run.
    std::function<void(int resets)> replay_resets;
  };

  explicit bus_relay_runner(context c) : c_(std::move(c)) {}

  bus_relay_point identify(int delay) {
    const campaign_request& req = c_.request;
    const bool speed_loop = req.loop == "speed";
    bus_relay_point p;
    p.index = next_index_++;
    p.delay_samples = delay;
    p.filter_tc_s = c_.filter_tc_s;
    p.estimator = req.estimator == "df" ? tuner::nyquist_estimator::describing_function : tuner::nyquist_estimator::fourier;
    ctrl_command_t relay = c_.base_command();
    relay.mode = ctrl_command_t::MODE_RELAY;
    relay.relay_amplitude = req.relay_amplitude;
    relay.relay_bias = req.relay_bias;
    relay.relay_delay_samples = delay;
    relay.record_samples = req.record_samples;
    relay.relay_filter_tc_s = c_.filter_tc_s;
    // The speed loop's relay runs about w_0: i_q* = i_q0 +- U (firmware/controller.cpp).
    if (speed_loop) relay.reference = req.speed_rad_s;
    c_.link.event(campaign_id_, "experiment_started", p.index,
                  {{"delay_samples", delay}, {"filter_tc_s", c_.filter_tc_s}, {"relay_amplitude", req.relay_amplitude},
                   {"sample_time_s", c_.sample_time_s}});
    // A resumed run's stored test (with what the rig said while it ran) is analysed, not run again.
    if (const replayed_relay_test kept = replayed_relay(p.index); kept.record) {
      p.sample_time_s = kept.sample_time_s;
      p.experiment_retries = kept.retries;
      identify_relay_test(p, req, *kept.record, kept.truth, kept.status ? &*kept.status : nullptr, kept.ack);
      c_.replay_resets(kept.retries + 1);
      ++c_.tests_replayed;
      replayed_points_.insert(p.index);
      band_.add(p);
      return p;
    }
    const tuner::relay_record rec = c_.run_test(relay, p.index, p.experiment_retries, nullptr, 0);
    p.sample_time_s = c_.link.record_sample_time_s() > 0 ? c_.link.record_sample_time_s() : c_.sample_time_s;
    if (c_.store)
      c_.store->add_record(c_.run_id, p.index, "relay",
                           {{"sample_time_s", p.sample_time_s}, {"relay_output", rec.relay_output},
                            {"relay_input", rec.relay_input}, {"loop_input", rec.plant_input},
                            {"loop_output", rec.plant_output}, {"experiment_retries", p.experiment_retries},
                            {"messages", test_messages_json(c_.test_ack, c_.link.truth(), c_.link.status())}});
    identify_relay_test(p, req, rec, c_.link.truth(), c_.link.status(), c_.test_ack);
    band_.add(p);
    return p;
  }

  const tuner::true_loop* truth(const bus_relay_point& p) const { return p.truth_loop.get(); }
  bool predict_step() const { return true; }

  // `smith_model`: the step runs with the firmware's Smith predictor on this
  // model (ctrl_command_t.smith_model_*; a current or the scalar loop).
  std::optional<step_validation> validate(const bus_relay_point& p, const bus_design& d,
                                          const tuner::first_order_plant* smith_model = nullptr) {
    const campaign_request& req = c_.request;
    ctrl_command_t step = c_.base_command();
    step.mode = ctrl_command_t::MODE_STEP;
    step.current_kp = d.design.gains.kp;
    step.current_ki = d.design.gains.ki;
    if (smith_model) {
      step.smith_model_k = smith_model->k;
      step.smith_model_p_rad_s = smith_model->p;
      step.smith_model_dead_time_s = smith_model->dead_time_s;
    }
    if (req.loop == "speed") {
      step.speed_kp = d.design.gains.kp;
      step.speed_ki = d.design.gains.ki;
      step.current_kp = req.inner_kp;
      step.current_ki = req.inner_ki;
    }
    step.step_amplitude = req.step_amplitude;
    step.record_samples = req.validation_samples;
    int retries = 0;
    tuner::relay_record srec;
    if (req.loop == "speed") {
      // The step runs about w_0: the designed loop first holds w_0 (from rest,
      // for five periods of the identified point, about its crossover), then
      // the reference steps by dw, bumpless. dw keeps the proportional kick
      // within kSpeedStepKickShare of the relay amplitude.
      const double dw_max = kSpeedStepKickShare * req.relay_amplitude / d.design.gains.kp;
      step.reference = req.speed_rad_s;
      step.step_amplitude = std::copysign(std::min(std::abs(req.step_amplitude), dw_max), req.step_amplitude);
    }
    const int record_index = p.index * 100 + validations_[p.index]++;
    // A resumed run's stored step (the speed loop's already about w_0) is measured, not run again; only
    // a replayed point's: a point whose relay test ran again has new designs, whose steps run too.
    const bool replayed_point = replayed_points_.count(p.index) > 0;
    if (const json* kept = replayed_point ? c_.resume->record(record_index, "step") : nullptr) {
      c_.replay_resets(kept->value("experiment_retries", 0) + 1);
      ++c_.tests_replayed;
      return measure_validation(req, record_from_json(*kept), step.step_amplitude, p.sample_time_s, d);
    }
    if (req.loop == "speed") {
      ctrl_command_t hold = step;
      hold.mode = ctrl_command_t::MODE_CLOSED_LOOP;
      hold.step_amplitude = 0.0;
      hold.record_samples = 0;
      const double settle_s = std::max(0.3, 5.0 * 2.0 * std::numbers::pi / p.chosen()->omega_rad_s);
      const auto settle_steps = static_cast<std::int64_t>(std::ceil(settle_s / c_.current_sample_time_s));
      srec = c_.run_test(step, p.index, retries, &hold, settle_steps);
      for (double& y : srec.plant_output) y -= req.speed_rad_s;  // the step about w_0
    } else {
      srec = c_.run_test(step, p.index, retries, nullptr, 0);
    }
    const step_validation v = measure_validation(req, srec, step.step_amplitude, p.sample_time_s, d);
    if (c_.store)
      c_.store->add_record(c_.run_id, record_index, "step",
                           {{"sample_time_s", p.sample_time_s}, {"loop_output", srec.plant_output},
                            {"loop_input", srec.plant_input}, {"experiment_retries", retries}});
    return v;
  }

  void set_campaign_id(const std::string& id) { campaign_id_ = id; }
  // The identified band and the last usable point's truth (the Nyquist plot's true curve).
  const identified_band& band() const { return band_; }

 private:
  // A resumed run's relay test `index`, if stored with the messages it ran with.
  struct replayed_relay_test {
    std::optional<tuner::relay_record> record;
    double sample_time_s = 0.0;
    int retries = 0;
    ctrl_ack_t ack{};
    std::optional<ground_truth_t> truth;
    std::optional<plant_status_t> status;
  };
  replayed_relay_test replayed_relay(int index) const {
    replayed_relay_test t;
    const json* kept = c_.resume ? c_.resume->record(index, "relay") : nullptr;
    if (!kept || !kept->contains("messages")) return t;  // kept before messages were: run again
    const json& m = kept->at("messages");
    if (!decode_hex_message(m.at("ack"), t.ack)) return t;
    if (!m.at("truth").is_null() && !decode_hex_message(m.at("truth"), t.truth.emplace())) return t;
    if (!m.at("status").is_null() && !decode_hex_message(m.at("status"), t.status.emplace())) return t;
    t.sample_time_s = kept->at("sample_time_s").get<double>();
    t.retries = kept->value("experiment_retries", 0);
    t.record = record_from_json(*kept);
    return t;
  }

  context c_;
  std::string campaign_id_;
  int next_index_ = 0;
  std::map<int, int> validations_;  // steps run per point (their records' ids: index * 100 + n)
  std::set<int> replayed_points_;    // points whose relay test a resumed run analysed from its record
  identified_band band_;
};

// The campaign's events and stored points, as the engine reports them.
struct bus_campaign_observer {
  rig_link& link;
  const std::string& campaign_id;
  store::run_store* store;
  std::int64_t run_id;
  json& points;
  void identified(const bus_relay_point& p) { link.event(campaign_id, "point_identified", p.index, point_json(p)); }
  void designed(const bus_relay_point& p, const bus_design& d) {
    link.event(campaign_id, "gains_designed", p.index, design_json(d, p));
  }
  void validated(const bus_relay_point& p, const bus_design& d) {
    link.event(campaign_id, "validation_result", p.index, design_json(d, p));
  }
  const campaign_observer& observer;
  void finished(const bus_campaign_point& pt) {
    json point = finished_point_json(pt);
    if (store) {
      store->add_point(run_id, pt.identification.index, point);
      if (observer.point_committed) observer.point_committed(run_id, pt.identification.index);
    }
    points.push_back(std::move(point));
  }
};

}  // namespace

std::optional<double> model_bandwidth_rad_s(const tuner::first_order_plant& model, const tuner::pi_gains& gains) {
  tuner::evaluation_options opt;
  opt.step_response = false;  // margins and bandwidth only
  return tuner::evaluate_pi_loop(model, gains.kp, gains.ki, opt).bandwidth_rad_s;
}

namespace {

// The least sampled dead time h - T_s/2 of a fitted model that a Smith design
// is made for [samples]: 4 times what the fit returns on seed1-first-order, a
// plant without delay (0.0025 samples).
constexpr double kSmithMinDelaySamples = 0.01;

// A predicted Smith-predictor step as the design rows show a loop (no margins: the
// predictor's loop is not C P; no bandwidth).
tuner::loop_evaluation smith_evaluation(const tuner::smith_loop_prediction& p) {
  tuner::loop_evaluation ev;
  ev.stable = p.stable;
  if (p.stable) {
    ev.overshoot_pct = p.step.overshoot_pct;
    ev.rise_time_s = p.step.rise_time_s;
    ev.settling_time_s = p.step.settling_time_s;
    ev.iae = p.step.iae;
    ev.ise = p.step.ise;
  }
  return ev;
}

// Whether the plant's ground truth describes a DC load machine (dc-load's Fig. 13a rig).
bool has_load_machine(const std::optional<ground_truth_t>& g) {
  if (!g) return false;
  const json p = json::parse(g->parameters_json, nullptr, false);
  return p.is_object() && p.contains("load_ke_vs_rad");
}

// Seed 2 in the loop (campaign_request::lambert_w, ::smith): each PI on the
// model fitted to the identified points, predicted on that model (what the
// tuner knows), scored on the true loop (never used to tune) and validated by
// the same step on the rig as the phase-margin designs, at the operating
// conditions of the last usable point. Each is reported as it ends (event
// pole_placement_design) and returned as JSON. The methods differ only in the
// design and its two predictions (seed2_design below); the rest is one path.
//   lambert_w  dominant pole placement (seed 2 eqs. 7-13), the firmware's PI alone;
//   smith      the delay-free loop's poles (seed 2 eq. 14), the firmware's PI with
//              its Smith predictor on the fitted model (the model in the command).
json pole_placement_designs(bus_relay_runner& runner,
                            const tuner::campaign_table_of<bus_relay_point, step_validation>& table,
                            const campaign_request& req, rig_link& link, const std::string& campaign_id) {
  json out = json::array();
  const bus_relay_point* at = nullptr;
  for (const auto& pt : table.points)
    if (pt.identification.usable()) at = &pt.identification;
  const tuner::first_order_plant* model = table.model ? &table.model->model : nullptr;
  // What a method gives back: the failure, or the gains and the two
  // predictions (model_predicted and d.scored) in r and d.
  using seed2_design =
      std::function<std::string(pole_placement_result& r, bus_design& d, const tuner::true_loop* truth, double horizon_s)>;
  auto run = [&](const char* method, const pole_placement_spec& spec, const seed2_design& design) {
    pole_placement_result r;
    r.spec = spec;
    r.method = method;
    if (!model || !at) {
      r.failure = "no model: fewer than two usable points at distinct frequencies";
    } else if (!(model->dead_time_s > 0.0)) {
      r.failure = "the fitted model has no dead time (h = 0): seed 2's designs are for a plant with dead time";
    } else {
      r.omega_n_rad_s = spec.omega_n_rad_s ? *spec.omega_n_rad_s : *spec.omega_n_dead_time / model->dead_time_s;
      bus_design& d = r.design.emplace();
      const double horizon_s = 60.0 * 2.0 * std::numbers::pi / at->chosen()->omega_rad_s;
      r.failure = design(r, d, runner.truth(*at), horizon_s);
      if (r.failure.empty()) {
        d.design.reachable = true;
        if (d.scored) {
          d.achieved_phase_margin_deg = d.scored->achieved_phase_margin_deg();
          d.achieved_bandwidth_rad_s = d.scored->achieved_bandwidth_rad_s();
        }
        if (req.validate) d.validation = runner.validate(*at, d, r.smith_model ? &*r.smith_model : nullptr);
        r.delay_samples = at->delay_samples;
      }
    }
    const json j = pole_placement_json(r, r.failure.empty() ? at : nullptr);
    link.event(campaign_id, "pole_placement_design", r.failure.empty() ? at->index : -1, j);
    out.push_back(j);
  };
  for (const auto& spec : req.lambert_w)
    run("lambert_w", spec, [&](pole_placement_result& r, bus_design& d, const tuner::true_loop* truth, double horizon_s) {
      const auto placed = tuner::design_lambert_w_pi(*model, spec.zeta, *r.omega_n_rad_s);
      if (!placed.design) return placed.failure;
      r.dominant = placed.design->dominant;
      const tuner::pi_gains& g = placed.design->gains;
      tuner::evaluation_options eo;
      eo.horizon_s = horizon_s;
      r.model_predicted = tuner::evaluate_pi_loop(*model, g.kp, g.ki, eo);
      d.phase_margin_deg = r.model_predicted->margins.phase_margin_deg.value_or(0.0);
      d.design.gains = g;
      if (truth) d.scored = truth->score(g, horizon_s, true, false);
      return std::string();
    });
  for (const auto& spec : req.smith)
    run("smith", spec, [&](pole_placement_result& r, bus_design& d, const tuner::true_loop* truth, double horizon_s) {
      const double ts = at->sample_time_s;
      r.sample_time_s = ts;
      if (req.loop == "speed") return smith_request_refusal(req);
      // The sampled loop's own dead time, h - T_s/2 (the fit includes the hold's
      // half period). On a plant without any (seed1-first-order) the fit
      // returns 0.0025 samples: below kSmithMinDelaySamples it is the fit's
      // rounding, not a delay.
      const double delay_samples = (model->dead_time_s - 0.5 * ts) / ts;
      if (!(delay_samples >= kSmithMinDelaySamples))
        return fmt::format("the fitted model has no dead time beyond the hold's T_s/2: (h - T_s/2)/T_s = {:.3g} samples "
                           "(h = {:.4g} s, T_s/2 = {:.4g} s), below {} (4 times what the fit returns on a plant without "
                           "delay): the sampled loop has no delay for a Smith predictor to take out",
                           delay_samples, model->dead_time_s, 0.5 * ts, kSmithMinDelaySamples);
      if (!(model->p > 0.0))
        return std::string("the fitted model is an integrator (p = 0): the predictor runs its model open loop, and only "
                           "a stable model stays bounded");
      const tuner::smith_pi_design pi = tuner::design_smith_pi(*model, spec.zeta, *r.omega_n_rad_s);
      if (pi.gains.kp < 0.0)
        return fmt::format("seed 2 eq. 14 gives K_p = {:.4g} < 0 ({}); the firmware takes K_p >= 0: ask for a larger "
                           "zeta omega_n", pi.gains.kp, *pi.warning);
      d.design.gains = pi.gains;
      r.smith_model = *model;
      try {
        // The sampled loop as the firmware runs it: on the model (a perfect one), and on the truth.
        const auto on_model = tuner::predict_smith_loop_on_model(*model, pi.gains, ts, horizon_s);
        r.model_predicted = smith_evaluation(on_model);
        if (const auto* plant_loop = dynamic_cast<const tuner::sampled_plant_loop*>(truth))
          d.scored = tuner::design_score{
              smith_evaluation(tuner::predict_smith_loop(*model, plant_loop->plant(), pi.gains, ts, horizon_s)),
              std::nullopt};
      } catch (const std::invalid_argument& e) {
        return std::string("the fitted model does not fit the firmware's predictor: ") + e.what();
      }
      return std::string();
    });
  return out;
}

// Relay auto-ranging (campaign_request::relay_target_amplitude): short relay
// tests at the grid's longest delay (a low-pass loop oscillates slowest and
// largest there, so the target bounds the grid's oscillations), from
// relay_amplitude up, each a test from rest as
// the grid's are. A linear loop's oscillation grows in proportion to U (seed 1
// eq. 13: a = |P| 4U/pi), so U is scaled by target / measured, raised at most 4x
// per test and never beyond the loop's relay limit; it stops within
// [kRangeLow, kRangeHigh] of the target, at the limit, or after kRangeTests.
// A test that does not oscillate (a relay too small to switch against the
// loop's offsets) doubles U. Returns {"target_amplitude", "relay_amplitude", "tests"}.
template <class RunTest, class BaseCommand>
relay_ranging_result range_relay(const campaign_request& req, double relay_limit, double sample_time_s,
                                 double filter_tc_s, RunTest& run_test, BaseCommand& base_command) {
  constexpr double kRangeLow = 0.8, kRangeHigh = 1.25, kMaxRaise = 4.0;
  constexpr int kRangeTests = 6, kRangeRecordSamples = 1024;
  relay_ranging_result out;
  out.target_amplitude = *req.relay_target_amplitude;
  const double target = out.target_amplitude;
  const double limit = relay_limit - std::abs(req.relay_bias);
  double u = std::min(req.relay_amplitude, limit);
  for (int n = 0; n < kRangeTests; ++n) {
    ctrl_command_t relay = base_command();
    relay.mode = ctrl_command_t::MODE_RELAY;
    relay.relay_amplitude = u;
    relay.relay_bias = req.relay_bias;
    relay.relay_delay_samples = *std::max_element(req.delays_samples.begin(), req.delays_samples.end());
    relay.record_samples = std::min(kRangeRecordSamples, req.record_samples);
    relay.relay_filter_tc_s = filter_tc_s;
    if (req.loop == "speed") relay.reference = req.speed_rad_s;
    int retries = 0;
    const tuner::relay_record rec = run_test(relay, -1, retries, nullptr, 0);
    tuner::relay_analysis_options opt;
    opt.sample_time_s = sample_time_s;
    opt.loop_delay_s = relay.relay_delay_samples * sample_time_s;
    opt.filter_tc_s = filter_tc_s;
    const tuner::relay_analysis an = tuner::analyze_relay_record(rec, opt);
    relay_ranging_result::test& t = out.tests.emplace_back();
    t.relay_amplitude = u;
    double next = std::min(limit, 2.0 * u);  // no settled oscillation: a relay too small to switch cleanly
    if (an.ok() && an.amplitude > 0.0) {
      const double a = an.amplitude;  // (max - min)/2 of the relay input over the clean cycles
      t.amplitude = a;
      if ((a >= kRangeLow * target && a <= kRangeHigh * target) || (a < target && u >= limit)) break;
      next = std::min({limit, kMaxRaise * u, u * target / a});
    } else {
      t.why = an.ok() ? "no oscillation" : an.failure_reason;
    }
    if (next == u) break;
    u = next;
  }
  out.relay_amplitude = u;
  return out;
}

// Seed 1 step 5 on the rig (campaign_request::delay_search_bandwidth_hz): relay
// tests by bisection over the whole-sample delays in [min, max] of the request's
// delays (tuner::bisect_delay_for_bandwidth, the simulated search's own), each a
// test from rest as the grid's are, with its design at the request's one phase
// margin. A probe's bandwidth is its design's on the first-order-plus-dead-time
// model fitted to every point identified so far (model_bandwidth_rad_s: what the
// tuner knows; the truth only scores), so the shortest and the longest delay are
// identified first, before any decision, for a model to exist. The found design
// alone is validated by a step on the rig. The table's points are the probes in
// delay order (reported, and stored, as the search ends or fails).
struct delay_search_table {
  tuner::campaign_table_of<bus_relay_point, step_validation> table;
  delay_search_report report;
};

delay_search_table run_delay_search(bus_relay_runner& runner, const campaign_request& req,
                                    tuner::nyquist_estimator estimator, bus_campaign_observer& observer) {
  delay_search_table out;
  delay_search_report& report = out.report;
  const auto [shortest, longest] = std::minmax_element(req.delays_samples.begin(), req.delays_samples.end());
  report.min_delay_samples = *shortest;
  report.max_delay_samples = *longest;
  report.phase_margin_deg = req.phase_margins_deg.front();
  report.target_bandwidth_rad_s = 2.0 * std::numbers::pi * *req.delay_search_bandwidth_hz;
  std::map<int, bus_campaign_point> probed;  // by delay
  std::vector<tuner::nyquist_point> fourier_points;
  auto identify = [&](int m) -> const bus_campaign_point& {
    if (const auto it = probed.find(m); it != probed.end()) return it->second;
    bus_campaign_point pt{m, runner.identify(m), {}};
    observer.identified(pt.identification);
    if (const auto f = pt.identification.estimate(tuner::nyquist_estimator::fourier)) fourier_points.push_back(*f);
    if (const auto est = pt.identification.estimate(estimator)) {
      auto d = tuner::design_on_point<step_validation>(*est, report.phase_margin_deg, runner.truth(pt.identification),
                                                       runner.predict_step(), true);
      if (d.design.reachable) observer.designed(pt.identification, d);
      pt.designs.push_back(std::move(d));
    }
    return probed.emplace(m, std::move(pt)).first->second;
  };
  // The bandwidth of a probe's design on a model, or why there is none.
  auto bandwidth_on = [&](const std::optional<tuner::model_fit_result>& model, const bus_campaign_point& pt,
                          std::string& why_none) -> std::optional<double> {
    if (!pt.identification.usable()) {
      why_none = pt.identification.status();
      return std::nullopt;
    }
    if (pt.designs.empty()) {
      why_none = "no design";
      return std::nullopt;
    }
    if (!pt.designs.front().design.reachable) {
      why_none = design_json(pt.designs.front(), pt.identification).value("status", std::string("no design"));
      return std::nullopt;
    }
    if (!model) {
      why_none = "no model: fewer than two usable points at distinct frequencies";
      return std::nullopt;
    }
    const auto bw = model_bandwidth_rad_s(model->model, pt.designs.front().design.gains);
    if (!bw) why_none = "no -3 dB bandwidth on the fitted model";
    return bw;
  };
  std::map<int, std::optional<double>> decided;
  auto probe = [&](int m) {
    identify(report.min_delay_samples);  // the ends first: a model exists at the first decision
    identify(report.max_delay_samples);
    tuner::delay_probe p;
    p.bandwidth_rad_s = bandwidth_on(tuner::fit_campaign_model(fourier_points), identify(m), p.why_none);
    decided[m] = p.bandwidth_rad_s;
    return p;
  };
  // Every probe is reported and stored, in delay order, however the search ends.
  auto finish_points = [&] {
    out.table.model = tuner::fit_campaign_model(fourier_points);
    for (auto& [m, pt] : probed) {
      delay_search_report::probe& p = report.probes.emplace_back();
      p.delay_samples = m;
      p.point_index = pt.identification.index;
      p.decided_bandwidth_rad_s = decided.count(m) ? decided.at(m) : std::nullopt;
      p.bandwidth_rad_s = bandwidth_on(out.table.model, pt, p.why_none);
      observer.finished(pt);
      out.table.points.push_back(std::move(pt));
    }
    probed.clear();
    std::vector<tuner::delay_probe> final_bandwidths;
    for (const auto& p : report.probes) final_bandwidths.push_back({p.delay_samples, p.bandwidth_rad_s, p.why_none});
    report.monotone = tuner::bandwidth_non_increasing(final_bandwidths);
  };
  try {
    const tuner::delay_search_outcome found = tuner::bisect_delay_for_bandwidth(
        probe, report.target_bandwidth_rad_s, report.min_delay_samples, report.max_delay_samples);
    if (found.found) {
      report.delay_samples = found.loop_delay_samples;
      bus_campaign_point& pt = probed.at(found.loop_delay_samples);
      bus_design& d = pt.designs.front();
      if (req.validate) {
        d.validation = runner.validate(pt.identification, d);
        if (d.validation) observer.validated(pt.identification, d);
      }
    } else {
      report.failure_reason = found.failure_reason;
    }
  } catch (...) {
    finish_points();  // the points identified before the failure, as the grid keeps them
    throw;
  }
  finish_points();
  return out;
}

}  // namespace

campaign_outcome run_campaign(const campaign_request& request, const rig_endpoint& at, store::run_store* store,
                              const campaign_observer& observer, const std::atomic<bool>& stop,
                              const std::string& campaign_id, const campaign_resume* resume) {
  campaign_request req = request;  // its relay amplitude may be auto-ranged (below)
  campaign_outcome out;
  out.campaign_id = resume ? resume->campaign_id : campaign_id.empty() ? new_campaign_id() : campaign_id;
  // The run's owner shows it is alive (store/run_store.hpp, "interrupted runs").
  auto last_touch = steady_clock::now();
  auto touch_run = [&] {
    if (!store || !out.run_id || steady_clock::now() - last_touch < seconds(1)) return;
    last_touch = steady_clock::now();
    try {
      store->touch_run(out.run_id);
    } catch (const std::exception&) {
      // A busy store is no reason to stop an experiment; the next touch follows.
    }
  };
  rig_link link(at, req.rig_id, observer, stop, touch_run);
  loss_count losses;
  const std::int8_t loop = loop_code(req.loop);
  const bool current_loop = req.loop == "current_d" || req.loop == "current_q";
  const double t_exp = req.experiment_timeout_s;

  auto base_command = [&] {
    ctrl_command_t c{};
    c.loop = loop;
    if (req.loop == "speed") c.current_kp = req.inner_kp, c.current_ki = req.inner_ki;
    c.current_limit_a = req.current_limit_a;
    c.voltage_limit_v = req.voltage_limit_v;
    return c;
  };
  // Disables the controller; returns its acknowledgement (it carries the
  // loops' sample times).
  auto disable = [&] {
    ctrl_command_t off = base_command();
    off.mode = ctrl_command_t::MODE_DISABLED;
    return link.command(off, 5.0);
  };
  // Disables the controller and resets the plant (counted: a resumed run's replays reset as many times).
  int plant_resets = 0;
  auto plant_at_rest = [&] {
    ++plant_resets;
    const ctrl_ack_t ack = disable();
    link.scenario(rest_scenario(current_loop, req.loop == "speed" && req.load_connected), 10.0);  // seed 1 Fig. 17
    return ack;
  };

  // Runs one test from rest and returns its record. A lost block (a datagram
  // dropped by a starved receiver on a loaded host) makes a record useless for
  // identification: the test is repeated, at most twice, and counted. A lost
  // last block is a gap too: the record's length is known.
  // `settle` (optional): a closed loop run first, for `settle_steps` plant
  // steps, from which `command` continues bumpless (a speed step from w_0).
  ctrl_ack_t test_ack{};  // the acknowledgement of the last test: the settings it ran with
  auto run_test = [&](const ctrl_command_t& command, int index, int& retries, const ctrl_command_t* settle,
                      std::int64_t settle_steps) {
    for (retries = 0;; ++retries) {
      plant_at_rest();
      if (settle) {
        link.command(*settle, 5.0);
        link.wait_plant_steps(settle_steps, t_exp);
      }
      test_ack = link.command(command, 5.0);
      try {
        return link.collect_record(t_exp);
      } catch (const record_gap& gap) {
        ++losses.record_gaps;
        losses.samples_lost += link.record_samples_missing();
        if (retries >= 2) throw campaign_failure(gap.what());
        ++losses.tests_repeated;
        link.event(out.campaign_id, "error", index, {{"error", std::string(gap.what()) + "; repeating the test"}});
      }
    }
  };

  const experiment_end end = run_experiment([&] {
    // Nothing moves before the request is known to fit the plant: the
    // controller is only disabled (its acknowledgement carries the sample
    // times) and the plant is listened to, not reset.
    const ctrl_ack_t first = disable();
    // The filter's default needs the tested loop's sample time, which the
    // controller reports in its acknowledgement.
    const double ts = req.loop == "speed" ? first.speed_sample_time_s : first.current_sample_time_s;
    link.set_sample_times(first.current_sample_time_s, ts);
    const double tf = req.filter_tc_s.value_or(ts / 0.3);
    if (const std::string why = speed_request_refusal(req); !why.empty()) throw campaign_refused(why);
    if (const std::string why = smith_request_refusal(req); !why.empty()) throw campaign_refused(why);
    if (req.delay_search_bandwidth_hz && (req.phase_margins_deg.size() != 1 || req.delays_samples.empty()))
      throw campaign_refused("phase_margins_deg: the delay search designs at one phase margin over a range of delays: "
                             "expected one margin and delays, got " + json(req.phase_margins_deg).dump() + " and " +
                             json(req.delays_samples).dump());
    const plant_facts facts = link.learn_plant(2.5);  // two periods of the ground truth and the heartbeat
    const std::string plant_name = !facts.preset.empty() ? facts.preset : "unknown";
    // The run continues on the plant it began on, or not at all (nothing moved yet).
    if (resume && plant_name != resume->plant)
      throw campaign_refused("--resume: run " + std::to_string(resume->run_id) + " ran on plant '" + resume->plant +
                             "': expected rig '" + req.rig_id + "' to run it, got '" + plant_name + "'");
    // A new run is kept from here, refused or not; a resumed one is taken over
    // only once nothing refuses it (a refusal leaves it as it was, to resume).
    if (!resume && store) out.run_id = store->begin_run({out.campaign_id, req.rig_id, req.loop, plant_name, req.to_json()});
    if (const std::string why = refusal_on_plant(req, facts); !why.empty()) throw campaign_refused(why);
    if (req.load_connected && !has_load_machine(link.truth()))
      throw campaign_refused("load_connected: rig '" + req.rig_id + "' (" + plant_name +
                             ") has no DC load machine to clutch in: expected false, got true");
    if (resume) {
      if (store && !store->resume_run(resume->run_id))
        throw campaign_refused("--resume: run " + std::to_string(resume->run_id) +
                               " was taken over by another process meanwhile");
      out.run_id = resume->run_id;
    }
    link.event(out.campaign_id, "campaign_started", -1, {{"request", req.to_json()}, {"run_id", out.run_id}, {"plant", plant_name}});
    if (req.relay_target_amplitude) {
      // Kept as a record of its own (index -1): a resumed run's grid runs at the amplitude its tests ran at.
      if (const json* kept = resume ? resume->record(-1, "ranging") : nullptr) {
        req.relay_amplitude = kept->at("relay_amplitude").get<double>();
        out.relay_ranging = kept->at("ranging");
        for (int n = kept->value("resets", 0); n > 0; --n) plant_at_rest();  // as the runner's replays (below)
        ++out.tests_replayed;
      } else {
        const int resets_before = plant_resets;
        const relay_ranging_result ranged =
            range_relay(req, relay_output_limit(req, facts), ts, tf, run_test, base_command);
        const int resets_in_ranging = plant_resets - resets_before;
        req.relay_amplitude = ranged.relay_amplitude;
        out.relay_ranging = relay_ranging_json(ranged);
        if (store && out.run_id)
          store->add_record(out.run_id, -1, "ranging",
                            {{"relay_amplitude", req.relay_amplitude}, {"ranging", out.relay_ranging},
                             {"resets", resets_in_ranging}});
      }
    }

    bus_relay_runner runner({req, link, store, out.run_id, ts, first.current_sample_time_s, tf, run_test,
                             base_command, test_ack, resume, out.tests_replayed, [&](int resets) {
                               for (int n = 0; n < resets; ++n) plant_at_rest();
                             }});
    runner.set_campaign_id(out.campaign_id);
    const tuner::campaign_grid grid{req.delays_samples, req.phase_margins_deg,
                                    req.estimator == "df" ? tuner::nyquist_estimator::describing_function
                                                          : tuner::nyquist_estimator::fourier,
                                    req.validate, true};
    bus_campaign_observer points{link, out.campaign_id, store, out.run_id, out.points, observer};
    tuner::campaign_table_of<bus_relay_point, step_validation> table;
    if (req.delay_search_bandwidth_hz) {
      delay_search_table searched = run_delay_search(runner, req, grid.estimator, points);
      table = std::move(searched.table);
      out.delay_search = std::move(searched.report);
    } else {
      table = tuner::run_relay_campaign(runner, grid, points);
    }
    out.model = table.model;
    out.designs = design_summaries(table);
    if (!req.lambert_w.empty() || !req.smith.empty())
      out.pole_placement = pole_placement_designs(runner, table, req, link, out.campaign_id);
    for (const auto& pt : table.points)
      if (const auto f = pt.identification.estimate(tuner::nyquist_estimator::fourier)) out.fourier_points.push_back(*f);
    // The true Nyquist curve around the identified band, for the plot (ground truth).
    out.truth_nyquist = runner.band().truth_curve();
  }, observer);
  out.status = end.status;
  out.error = end.error;
  // Every way out de-energises the rig, and says what was confirmed. A fault the
  // plant reports meanwhile (its watchdog acting on a silent controller) is
  // named beside the reason the experiment ended.
  out.de_energised = link.de_energise(base_command());
  if (out.de_energised.contains("plant_fault")) {
    const std::string fault = out.de_energised["plant_fault"].get<std::string>();
    if (!out.error.empty() && out.error.find(fault) == std::string::npos) out.error += "; then the plant: " + fault;
  }
  out.losses = losses.to_json();
  if (!out.error.empty()) link.event(out.campaign_id, "error", -1, {{"error", out.error}});
  const json summary{{"status", out.status},
                     {"error", out.error},
                     {"truth_nyquist", out.truth_nyquist},
                     {"pole_placement", out.pole_placement},
                     {"losses", out.losses},
                     {"de_energised", out.de_energised}};
  try {
    if (store && out.run_id) store->finish_run(out.run_id, out.status, summary);
  } catch (const std::exception& e) {
    out.error += (out.error.empty() ? "" : "; ") + std::string(e.what());
  }
  link.event(out.campaign_id, "campaign_finished", -1,
             {{"status", out.status}, {"error", out.error}, {"run_id", out.run_id}, {"losses", out.losses}});
  return out;
}

campaign_outcome run_campaign_on_rigs(const campaign_request& request, const std::vector<std::string>& rig_ids,
                                      const rig_endpoint& at, store::run_store* store,
                                      const campaign_observer& observer, const std::atomic<bool>& stop) {
  // A search is sequential (each delay depends on the last): it runs on the first rig.
  if (rig_ids.size() <= 1 || request.delay_search_bandwidth_hz) {
    campaign_request one = request;
    if (!rig_ids.empty()) one.rig_id = rig_ids.front();
    return run_campaign(one, at, store, observer, stop);
  }
  // Delay i goes to rig i mod N: neighbouring delays (similar test lengths) on different rigs.
  const std::size_t n = std::min(rig_ids.size(), request.delays_samples.size());
  std::vector<campaign_request> parts(n, request);
  for (std::size_t r = 0; r < n; ++r) {
    parts[r].rig_id = rig_ids[r];
    parts[r].delays_samples.clear();
    parts[r].lambert_w.clear();  // a rig's share of the points is not the model (below)
    parts[r].smith.clear();
  }
  for (std::size_t i = 0; i < request.delays_samples.size(); ++i) parts[i % n].delays_samples.push_back(request.delays_samples[i]);
  std::vector<campaign_outcome> outs(n);
  // The rigs' campaigns stop together: on the caller's stop (relayed every 10 ms) or
  // when one of them ends without finishing.
  std::atomic<bool> part_stop{false}, all_ended{false};
  {
    std::thread relay_stop([&] {
      while (!all_ended.load()) {
        if (stop.load()) part_stop.store(true);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    });
    std::vector<std::thread> threads;
    for (std::size_t r = 0; r < n; ++r)
      threads.emplace_back([&, r] {
        outs[r] = run_campaign(parts[r], at, store, observer, part_stop);
        if (outs[r].status != "finished") part_stop.store(true);
      });
    for (auto& t : threads) t.join();
    all_ended.store(true);
    relay_stop.join();
  }
  // The merged table: the rigs' points in the request's delay order.
  campaign_outcome out;
  out.status = "finished";
  out.points = nlohmann::json::array();
  std::vector<std::string> campaign_ids, errors;
  nlohmann::json per_rig = nlohmann::json::array();
  bool acknowledged = true, inverter_off = true;
  int tests_repeated = 0, record_gaps = 0;
  std::int64_t samples_lost = 0;
  for (std::size_t r = 0; r < n; ++r) {
    const campaign_outcome& o = outs[r];
    campaign_ids.push_back(o.campaign_id);
    if (o.status != "finished") {
      // The first rig's own failure is the reason; the others were stopped for it.
      if (out.status == "finished" || (out.status == "stopped" && o.status != "stopped")) out.status = o.status;
      errors.push_back("rig '" + parts[r].rig_id + "': " + (o.error.empty() ? o.status : o.error));
    }
    if (!out.run_id) out.run_id = o.run_id;
    if (out.truth_nyquist.is_null()) out.truth_nyquist = o.truth_nyquist;
    acknowledged = acknowledged && o.de_energised.value("acknowledged", false);
    inverter_off = inverter_off && o.de_energised.value("inverter_off", false);
    per_rig.push_back({{"rig_id", parts[r].rig_id}, {"campaign_id", o.campaign_id}, {"run_id", o.run_id},
                       {"de_energised", o.de_energised}});
    tests_repeated += o.losses.value("tests_repeated", 0);
    record_gaps += o.losses.value("record_gaps", 0);
    samples_lost += o.losses.value("samples_lost", std::int64_t{0});
    out.fourier_points.insert(out.fourier_points.end(), o.fourier_points.begin(), o.fourier_points.end());
  }
  out.campaign_id = campaign_ids.front();
  for (std::size_t i = 1; i < campaign_ids.size(); ++i) out.campaign_id += "+" + campaign_ids[i];
  for (const auto& e : errors) out.error += (out.error.empty() ? "" : "; ") + e;
  out.de_energised = {{"acknowledged", acknowledged}, {"inverter_off", inverter_off}, {"rigs", per_rig}};
  out.losses = {{"tests_repeated", tests_repeated}, {"record_gaps", record_gaps}, {"samples_lost", samples_lost},
                {"blocks_lost", (samples_lost + 63) / 64}};
  int index = 0;
  for (std::size_t i = 0; i < request.delays_samples.size(); ++i) {
    const std::size_t r = i % n, k = i / n;
    if (k >= outs[r].points.size()) continue;  // that rig ended before it
    nlohmann::json p = outs[r].points[k];
    p["rig_id"] = parts[r].rig_id;
    p["index"] = index;
    for (auto d : outs[r].designs)
      if (d.point_index == static_cast<int>(k)) {
        d.point_index = index;
        out.designs.push_back(d);
      }
    out.points.push_back(std::move(p));
    ++index;
  }
  out.model = tuner::fit_campaign_model(out.fourier_points);
  // Seed 2's designs need the model of all the points and a rig to step them on
  // afterwards; spread over rigs, each rig fits only its share.
  for (const auto& [method, specs] : {std::pair<const char*, const std::vector<pole_placement_spec>*>{
                                          "lambert_w", &request.lambert_w},
                                      {"smith", &request.smith}})
    for (const auto& spec : *specs) {
      pole_placement_result r;
      r.spec = spec;
      r.method = method;
      r.failure = "not designed: the delays were spread over " + std::to_string(n) +
                  " rigs, and each fits its share of the points only; run seed 2's designs on one rig";
      out.pole_placement.push_back(pole_placement_json(r, nullptr));
    }
  for (auto& d : out.designs)
    d.model_bandwidth_rad_s = out.model ? model_bandwidth_rad_s(out.model->model, d.gains) : std::nullopt;
  return out;
}

}  // namespace relayrig::rig
