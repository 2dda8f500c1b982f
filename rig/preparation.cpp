#include "rig/preparation.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "rig/campaign_json.hpp"
#include "rig/rig_link.hpp"

namespace relayrig::rig {
namespace {

using json = nlohmann::json;

// The fewest samples a request may ask for: what the controller accepts.
constexpr int kMinSamples = firmware::kMinCalibrationSamples;
constexpr int kMaxSamples = 1'000'000;
constexpr double kExperimentTimeoutS = 30.0;

// The record of a preparation test as the store keeps test records: columns of samples.
json record_json(const tuner::relay_record& r, const char* a, const char* b, const char* c, const char* d) {
  return {{a, r.relay_output}, {b, r.relay_input}, {c, r.plant_input}, {d, r.plant_output}};
}

// One preparation test on a rig: the plant at rest (reset), the controller in
// `command`'s mode for its record, then disabled; `analyse` reads the record and
// the disabled controller's acknowledgement (its calibration in force). The
// same ways out as a campaign's: every one de-energises the rig.
// With record_duration_s > 0 the record lasts that long on the controller's
// clock (its period from its first acknowledgement); else record_samples.
template <class Analyse>
preparation_outcome prepare(const std::string& step_name, const json& spec, const std::string& rig_id,
                            ctrl_command_t command, double record_duration_s, bool rotor_locked, const rig_endpoint& at,
                            store::run_store* store, const campaign_observer& observer, const std::atomic<bool>& stop,
                            const std::string& campaign_id, Analyse analyse) {
  preparation_outcome out;
  const std::string id = campaign_id.empty() ? new_campaign_id() : campaign_id;
  std::int64_t run_id = 0;
  ctrl_command_t base = command;
  base.mode = ctrl_command_t::MODE_DISABLED;
  base.record_samples = 0;
  std::optional<rig_link> link;
  const experiment_end end = run_experiment([&] {
    link.emplace(at, rig_id, observer, stop, nullptr);
    const ctrl_ack_t first = link->command(base, 5.0);
    link->set_sample_times(first.current_sample_time_s, first.current_sample_time_s);
    if (record_duration_s > 0.0 && first.current_sample_time_s > 0.0)
      command.record_samples = std::max(
          kMinSamples, static_cast<int>(std::lround(record_duration_s / first.current_sample_time_s)));
    const plant_facts facts = link->learn_plant(2.5);
    if (!facts.drive())
      throw campaign_refused(step_name + ": calibrates a drive's phase-current and resolver sensors; rig '" + rig_id +
                             "' (" + (facts.preset.empty() ? "unknown" : facts.preset) + ") is a single-channel plant");
    if (store)
      run_id = store->begin_run({id, rig_id, step_name, facts.preset.empty() ? "unknown" : facts.preset, spec});
    link->event(id, "campaign_started", -1, {{"request", spec}, {"run_id", run_id}, {"plant", facts.preset}});
    link->scenario(rest_scenario(rotor_locked, false), 10.0);
    link->command(command, 5.0);
    const tuner::relay_record rec = link->collect_record(kExperimentTimeoutS);
    const ctrl_ack_t after = link->command(base, 5.0);
    const json record = analyse(rec, after, link->truth(), out);
    if (store && run_id) store->add_record(run_id, 0, step_name, record);
  }, observer);
  out.status = end.status;
  out.error = end.status == "failed" ? step_name + ": " + end.error : end.error;
  if (link) {
    out.de_energised = link->de_energise(base);
    if (out.de_energised.contains("plant_fault")) {
      const std::string fault = out.de_energised["plant_fault"].get<std::string>();
      if (out.error.find(fault) == std::string::npos) out.error += (out.error.empty() ? "" : "; then the plant: ") + fault;
      if (out.status == "finished") out.status = "failed";
    }
  }
  try {
    if (store && run_id) store->finish_run(run_id, out.status, preparation_json(out));
  } catch (const std::exception& e) {
    out.error += (out.error.empty() ? "" : "; ") + std::string(e.what());
  }
  if (link)
    link->event(id, "campaign_finished", -1, {{"status", out.status}, {"error", out.error}, {"run_id", run_id}});
  return out;
}

// The plant's sensor offsets from its ground truth (every preset field is in parameters_json).
std::optional<std::array<double, 3>> true_current_offsets(const std::optional<ground_truth_t>& g) {
  if (!g) return std::nullopt;
  const json p = json::parse(g->parameters_json, nullptr, false);
  std::array<double, 3> x{};
  if (p.is_object() && p.contains("current_offset_a")) {
    const json& o = p.at("current_offset_a");
    if (!o.is_array() || o.size() != 3) return std::nullopt;
    for (std::size_t k = 0; k < 3; ++k) x[k] = o[k].get<double>();
  }
  return x;  // absent: the preset has none (0)
}

}  // namespace

double wrap_angle_rad(double x) {
  const double two_pi = 2.0 * std::numbers::pi;
  x = std::fmod(x, two_pi);
  if (x > std::numbers::pi) x -= two_pi;
  if (x <= -std::numbers::pi) x += two_pi;
  return x;
}

preparation_request preparation_request::from_json(const json& j, const std::string& field) {
  if (!j.is_object())
    throw std::invalid_argument(field + ": expected an object {\"current_offsets\", \"resolver_alignment\"}, got " +
                                j.dump());
  preparation_request r;
  for (const auto& [key, value] : j.items())
    if (key != "current_offsets" && key != "resolver_alignment")
      throw std::invalid_argument(field + "." + key + ": unknown field (expected current_offsets, resolver_alignment)");
  auto positive = [&](const json& v, const std::string& name, double hi) {
    if (!v.is_number() || !std::isfinite(v.get<double>()) || !(v.get<double>() > 0.0) || v.get<double>() > hi)
      throw std::invalid_argument(name + ": expected a number in (0, " + fmt::format("{:g}", hi) + "], got " + v.dump());
    return v.get<double>();
  };
  if (j.contains("current_offsets")) {
    const json& c = j.at("current_offsets");
    const std::string name = field + ".current_offsets";
    if (c.is_boolean()) {
      if (c.get<bool>()) r.current_offset_samples = 4096;
    } else if (c.is_object()) {
      for (const auto& [key, value] : c.items())
        if (key != "samples") throw std::invalid_argument(name + "." + key + ": unknown field (expected samples)");
      const json n = c.value("samples", json(4096));
      if (!n.is_number_integer() || n.get<long long>() < kMinSamples || n.get<long long>() > kMaxSamples)
        throw std::invalid_argument(name + ".samples: expected an integer in [" + std::to_string(kMinSamples) + ", " +
                                    std::to_string(kMaxSamples) + "] (control periods averaged), got " + n.dump());
      r.current_offset_samples = n.get<int>();
    } else {
      throw std::invalid_argument(name + ": expected true, false or {\"samples\": N}, got " + c.dump());
    }
  }
  if (j.contains("resolver_alignment")) {
    const json& a = j.at("resolver_alignment");
    const std::string name = field + ".resolver_alignment";
    if (!a.is_object())
      throw std::invalid_argument(name + ": expected {\"current_a\", \"duration_s\"?}, got " + a.dump());
    for (const auto& [key, value] : a.items())
      if (key != "current_a" && key != "duration_s")
        throw std::invalid_argument(name + "." + key + ": unknown field (expected current_a, duration_s)");
    if (!a.contains("current_a"))
      throw std::invalid_argument(name + ".current_a: the alignment current: expected a value > 0 [A], got nothing");
    alignment al;
    al.current_a = positive(a.at("current_a"), name + ".current_a", 1e4);
    if (a.contains("duration_s")) al.duration_s = positive(a.at("duration_s"), name + ".duration_s", 60.0);
    r.resolver_alignment = al;
  }
  return r;
}

json preparation_request::to_json() const {
  json j = json::object();
  if (current_offset_samples) j["current_offsets"] = {{"samples", *current_offset_samples}};
  if (resolver_alignment)
    j["resolver_alignment"] = {{"current_a", resolver_alignment->current_a},
                               {"duration_s", resolver_alignment->duration_s}};
  return j;
}

preparation_outcome calibrate_current_offsets(const std::string& rig_id, int samples, double current_limit_a,
                                              double voltage_limit_v, const rig_endpoint& at,
                                              store::run_store* store, const campaign_observer& observer,
                                              const std::atomic<bool>& stop, const std::string& campaign_id) {
  ctrl_command_t c{};
  c.mode = ctrl_command_t::MODE_CALIBRATE_CURRENTS;
  c.loop = ctrl_command_t::LOOP_CURRENT_D;
  c.current_limit_a = current_limit_a;
  c.voltage_limit_v = voltage_limit_v;
  c.record_samples = samples;
  const json spec{{"current_offsets", {{"samples", samples}}}};
  return prepare("current_offsets", spec, rig_id, c, 0.0, true, at, store, observer, stop, campaign_id,
                 [&](const tuner::relay_record& rec, const ctrl_ack_t& ack, const std::optional<ground_truth_t>& g,
                     preparation_outcome& out) {
                   // The record: relay_output = i_a, relay_input = i_b, plant_input = i_c (raw readings).
                   if (static_cast<int>(rec.relay_output.size()) != samples)
                     throw campaign_failure(fmt::format("the record has {} samples, expected {}",
                                                        rec.relay_output.size(), samples));
                   current_offset_result r;
                   r.samples = samples;
                   const std::vector<double>* columns[3] = {&rec.relay_output, &rec.relay_input, &rec.plant_input};
                   for (std::size_t k = 0; k < 3; ++k) {
                     double sum = 0.0;
                     for (const double x : *columns[k]) sum += x;
                     r.record_mean_a[k] = sum / samples;
                     r.offset_a[k] = ack.current_offset_a[k];
                   }
                   r.truth_a = true_current_offsets(g);
                   out.current_offsets = r;
                   return record_json(rec, "ia_a", "ib_a", "ic_a", "angle_rad");
                 });
}

preparation_outcome align_resolver(const std::string& rig_id, const preparation_request::alignment& spec,
                                   const tuner::pi_gains& current_gains, double current_limit_a,
                                   double voltage_limit_v, const rig_endpoint& at, store::run_store* store,
                                   const campaign_observer& observer, const std::atomic<bool>& stop,
                                   const std::string& campaign_id) {
  ctrl_command_t c{};
  c.mode = ctrl_command_t::MODE_ALIGN_ANGLE;
  c.loop = ctrl_command_t::LOOP_CURRENT_D;
  c.current_kp = current_gains.kp;
  c.current_ki = current_gains.ki;
  c.current_limit_a = current_limit_a;
  c.voltage_limit_v = voltage_limit_v;
  c.reference = spec.current_a;
  // An alignment current beyond the limit is refused by the controller, naming `reference`
  // (firmware/controller.cpp validate); a cascade refuses it before anything moves.
  const preparation_request::alignment used = spec;
  const json request{{"resolver_alignment", {{"current_a", spec.current_a}, {"duration_s", spec.duration_s}}},
                     {"current_kp", current_gains.kp},
                     {"current_ki", current_gains.ki}};
  return prepare("resolver_alignment", request, rig_id, c, spec.duration_s, false, at, store, observer, stop,
                 campaign_id,
                 [&](const tuner::relay_record& rec, const ctrl_ack_t& ack, const std::optional<ground_truth_t>& g,
                     preparation_outcome& out) {
                   // The record: relay_output = forced angle, plant_output = the resolver's reading.
                   const std::size_t n = rec.relay_output.size();
                   if (n < static_cast<std::size_t>(kMinSamples))
                     throw campaign_failure(fmt::format("the record has {} samples, expected at least {}", n, kMinSamples));
                   double sc = 0.0, ss = 0.0;
                   // The controller's window: the samples from 0.75 N on (firmware/controller.cpp align_angle).
                   const auto from = static_cast<std::size_t>(std::ceil(0.75 * static_cast<double>(n)));
                   for (std::size_t i = from; i < n; ++i) {
                     sc += std::cos(rec.plant_output[i] - rec.relay_output[i]);
                     ss += std::sin(rec.plant_output[i] - rec.relay_output[i]);
                   }
                   alignment_result r;
                   r.current_a = used.current_a;
                   r.duration_s = used.duration_s;
                   r.record_estimate_rad = std::atan2(ss, sc);
                   double lo = 0.0, hi = 0.0;
                   for (std::size_t i = from; i < n; ++i) {
                     const double d = wrap_angle_rad(rec.plant_output[i] - rec.relay_output[i] - r.record_estimate_rad);
                     lo = std::min(lo, d), hi = std::max(hi, d);
                   }
                   r.settled_spread_rad = hi - lo;
                   r.offset_rad = ack.angle_offset_rad;
                   if (g) {
                     r.truth_rad = g->resolver_offset_rad;
                     r.error_rad = wrap_angle_rad(r.offset_rad - g->resolver_offset_rad);
                   }
                   out.resolver_alignment = r;
                   return record_json(rec, "forced_angle_rad", "id_forced_a", "vd_v", "angle_rad");
                 });
}

}  // namespace relayrig::rig
