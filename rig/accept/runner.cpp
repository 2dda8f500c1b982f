#include "rig/accept/runner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <mutex>
#include <thread>

#include "rig/rig_link.hpp"
#include "rig/step_metrics.hpp"

namespace relayrig::rig::accept {
namespace {

using json = nlohmann::json;
using namespace std::chrono;

json optional_number(const std::optional<double>& x) { return x && std::isfinite(*x) ? json(*x) : json(nullptr); }
std::optional<double> number_of(const json& j, const char* key) {
  if (!j.contains(key) || !j.at(key).is_number()) return std::nullopt;
  return j.at(key).get<double>();
}

// A figure for a failure message: 4 significant digits.
std::string figure(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", x);
  return buf;
}

// The design a campaign chose: the first design with gains of its first
// identified point (a case's request normally asks for one delay and one margin).
std::optional<json> chosen_design(const campaign_outcome& out) {
  for (const auto& p : out.points)
    if (p.contains("designs"))
      for (const auto& d : p.at("designs"))
        if (d.contains("kp") && d.contains("ki")) return d;
  return std::nullopt;
}

// The step's record, measured: y is the loop output about the step's start
// level (w_0 for a speed step about a held speed).
measurement measure(const std::vector<double>& y, double amplitude, double ts) {
  measurement m;
  const step_metrics f = measure_step(y, amplitude, ts);
  m.overshoot_pct = f.overshoot_pct;
  m.rise_time_s = f.rise_time_s;
  m.settling_time_s = f.settling_time_s;
  if (!y.empty()) {
    // The steady error over the last 10 % of the record (at least one sample):
    // one sample alone would carry the sensor noise (20 mA rms on the preset).
    const std::size_t n = std::max<std::size_t>(1, y.size() / 10);
    double sum = 0.0;
    for (std::size_t i = y.size() - n; i < y.size(); ++i) sum += std::abs(amplitude - y[i]);
    m.steady_error = sum / static_cast<double>(n);
  }
  return m;
}

class case_runner {
 public:
  case_runner(const rig_endpoint& at, const std::string& rig_id, const std::atomic<bool>& stop)
      : at_(at), rig_id_(rig_id), stop_(stop), link_(at, rig_id, observer_, stop, nullptr) {}

  std::string firmware_id() { return link_.controller_firmware_id(2.5); }
  // The plant's preset as its ground truth reports it ("" unknown: a bench without one).
  std::string plant_preset() { return link_.learn_plant(2.5).preset; }

  case_result run(const suite_case& c, std::size_t index) {
    const auto started = steady_clock::now();
    case_result r;
    r.index = index;
    r.name = c.name;
    r.loop = c.loop;
    r.rig_id = rig_id_;
    const bool speed = c.loop == "speed";
    ctrl_command_t base{};
    base.loop = loop_code(c.loop);
    base.current_limit_a = c.current_limit_a;
    base.voltage_limit_v = c.voltage_limit_v;
    try {
      // The gains: given, or chosen by the case's campaign on this rig.
      pi_gains_spec gains = c.gains.value_or(pi_gains_spec{});
      pi_gains_spec inner = c.current_gains.value_or(pi_gains_spec{});
      if (c.tune) {
        campaign_request req = *c.tune;
        req.rig_id = rig_id_;
        const campaign_outcome out = run_campaign(req, at_, nullptr, observer_, stop_);
        if (out.status == "stopped") throw campaign_stopped{};
        if (out.status != "finished") throw campaign_failure("tune: campaign " + out.status + ": " + out.error);
        const auto design = chosen_design(out);
        if (!design) throw campaign_failure("tune: the campaign identified no point with a design (see rig tune)");
        gains = {design->at("kp").get<double>(), design->at("ki").get<double>()};
        r.measured.achieved_phase_margin_deg = number_of(*design, "achieved_phase_margin_deg");
        r.measured.bandwidth_hz = number_of(*design, "bandwidth_hz");
        if (speed) inner = {req.inner_kp, req.inner_ki};
      }
      r.gains = {{"kp", gains.kp}, {"ki", gains.ki}};
      if (speed) {
        r.gains["current_kp"] = inner.kp;
        r.gains["current_ki"] = inner.ki;
        base.current_kp = inner.kp, base.current_ki = inner.ki;
        base.speed_kp = gains.kp, base.speed_ki = gains.ki;
      } else {
        base.current_kp = gains.kp, base.current_ki = gains.ki;
      }

      // From rest: disabled (the acknowledgement carries the sample times), the
      // plant reset to the case's bench with its faults.
      ctrl_command_t off = base;
      off.mode = ctrl_command_t::MODE_DISABLED;
      const ctrl_ack_t ack = link_.command(off, 5.0);
      const double ts = speed ? ack.speed_sample_time_s : ack.current_sample_time_s;
      if (!(ts > 0.0) || !(ack.current_sample_time_s > 0.0))
        throw campaign_failure("controller: its acknowledgement gave no sample time");
      link_.set_sample_times(ack.current_sample_time_s, ts);
      link_.scenario(c.scenario, 10.0);
      if (const plant_status_t* st = link_.status(); st && !st->scenario_refusal.empty())
        throw campaign_failure("plant refused the case's scenario: " + st->scenario_refusal);

      ctrl_command_t step = base;
      step.mode = ctrl_command_t::MODE_STEP;
      step.step_amplitude = c.step.amplitude;
      step.record_samples = static_cast<std::int32_t>(std::ceil(c.step.duration_s / ts));
      if (speed && c.step.speed_rad_s != 0.0) {
        // As a campaign's speed validation: w_0 held by the same loop first, then
        // the reference steps by the amplitude, bumpless (firmware/controller.cpp).
        ctrl_command_t hold = base;
        hold.mode = ctrl_command_t::MODE_CLOSED_LOOP;
        hold.reference = c.step.speed_rad_s;
        link_.command(hold, 5.0);
        link_.wait_plant_steps(static_cast<std::int64_t>(std::ceil(c.step.hold_s / ack.current_sample_time_s)),
                               30.0 + 20.0 * c.step.hold_s);
        step.reference = c.step.speed_rad_s;
      }
      link_.command(step, 5.0);
      tuner::relay_record rec = link_.collect_record_or_trip(30.0 + 20.0 * c.step.duration_s);
      const double record_ts = link_.record_sample_time_s() > 0 ? link_.record_sample_time_s() : ts;
      for (double& y : rec.plant_output) y -= step.reference;  // the step about its start level
      const plant_status_t* st = link_.status();
      const measurement m = measure(rec.plant_output, c.step.amplitude, record_ts);
      r.measured.overshoot_pct = m.overshoot_pct;
      r.measured.rise_time_s = m.rise_time_s;
      if (link_.plant_tripped()) {
        // The trip's time: the controller ends its record at the first sensors
        // that carry the fault (contract 4), so the record holds the samples
        // before it; its overshoot and rise are the loop's until then, and it
        // has neither settled nor a steady error.
        const auto kind = trip_of_fault_flags(st->fault_flags);
        if (!kind) throw campaign_failure(plant_fault_reason(*st));
        r.measured.trip = *kind;
        r.measured.trip_cause = st->trip_cause;
        r.measured.trip_time_s = static_cast<double>(rec.plant_output.size()) * record_ts;
      } else {
        r.measured.settling_time_s = m.settling_time_s;
        r.measured.steady_error = m.steady_error;
      }
      if (st) r.injected_faults = st->injected_faults;
      const std::vector<std::string> reasons = judge(c.expect, r.measured);
      r.status = reasons.empty() ? "passed" : "failed";
      for (const auto& why : reasons) r.reason += (r.reason.empty() ? "" : "; ") + why;
    } catch (const campaign_stopped&) {
      r.status = "error";
      r.reason = "stopped before the case ended";
      stopped_ = true;
    } catch (const std::exception& e) {
      r.status = "error";
      r.reason = e.what();
    }
    // Every case ends with the drive de-energised. A plant that latched a trip
    // holds its inverter off by itself; the controller's acknowledgement of
    // MODE_DISABLED is still asked for.
    r.de_energised = link_.de_energise(base);
    if (!r.de_energised.value("acknowledged", false) && !stopped_) {
      try {
        ctrl_command_t off = base;
        off.mode = ctrl_command_t::MODE_DISABLED;
        link_.command(off, 2.0);
        r.de_energised["acknowledged"] = true;
      } catch (const std::exception&) {
      } catch (const campaign_stopped&) {
      }
    }
    if (!r.de_energised.value("acknowledged", false) || !r.de_energised.value("inverter_off", false)) {
      const std::string why = "the drive was not confirmed de-energised: " + r.de_energised.dump();
      if (r.status != "error") r.status = "error", r.reason = why;
      else r.reason += "; " + why;
    }
    r.duration_s = duration<double>(steady_clock::now() - started).count();
    r.utc = utc_now();
    return r;
  }

  bool stopped() const { return stopped_; }

 private:
  rig_endpoint at_;
  std::string rig_id_;
  const std::atomic<bool>& stop_;
  campaign_observer observer_;
  rig_link link_;
  bool stopped_ = false;
};

}  // namespace

std::string utc_now() {
  const std::time_t t = system_clock::to_time_t(system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

json measurement::to_json() const {
  return {{"overshoot_pct", optional_number(overshoot_pct)},
          {"rise_time_s", optional_number(rise_time_s)},
          {"settling_time_s", optional_number(settling_time_s)},
          {"steady_error", optional_number(steady_error)},
          {"trip", trip_name(trip)},
          {"trip_cause", trip_cause.empty() ? json(nullptr) : json(trip_cause)},
          {"trip_time_s", optional_number(trip_time_s)},
          {"achieved_phase_margin_deg", optional_number(achieved_phase_margin_deg)},
          {"bandwidth_hz", optional_number(bandwidth_hz)}};
}

measurement measurement::from_json(const json& j) {
  measurement m;
  m.overshoot_pct = number_of(j, "overshoot_pct");
  m.rise_time_s = number_of(j, "rise_time_s");
  m.settling_time_s = number_of(j, "settling_time_s");
  m.steady_error = number_of(j, "steady_error");
  const std::string trip = j.value("trip", std::string("none"));
  for (const trip_kind k : {trip_kind::none, trip_kind::over_current, trip_kind::over_speed, trip_kind::over_voltage,
                            trip_kind::under_voltage, trip_kind::watchdog})
    if (trip == trip_name(k)) m.trip = k;
  if (j.contains("trip_cause") && j.at("trip_cause").is_string()) m.trip_cause = j.at("trip_cause").get<std::string>();
  m.trip_time_s = number_of(j, "trip_time_s");
  m.achieved_phase_margin_deg = number_of(j, "achieved_phase_margin_deg");
  m.bandwidth_hz = number_of(j, "bandwidth_hz");
  return m;
}

std::vector<std::string> judge(const expectation& e, const measurement& m) {
  std::vector<std::string> why;
  if (e.trip != trip_kind::none || m.trip != trip_kind::none) {
    if (m.trip != e.trip) {
      why.push_back(std::string("trip ") + trip_name(m.trip) +
                    (m.trip_time_s ? " at " + figure(*m.trip_time_s) + " s" : std::string()) + ", expected " +
                    trip_name(e.trip) + (m.trip_cause.empty() ? "" : " (" + m.trip_cause + ")"));
      return why;
    }
    if (e.trip_within_s && (!m.trip_time_s || *m.trip_time_s > *e.trip_within_s))
      why.push_back("trip time " + (m.trip_time_s ? figure(*m.trip_time_s) + " s" : std::string("unknown")) + " > " +
                    figure(*e.trip_within_s) + " s");
    return why;
  }
  auto bound = [&](const char* criterion, const std::optional<double>& measured, const std::optional<double>& limit,
                   const char* unit, const char* never) {
    if (!limit) return;
    if (!measured) {
      why.push_back(std::string(criterion) + " " + never + ", limit " + figure(*limit) + unit);
      return;
    }
    if (*measured > *limit) why.push_back(std::string(criterion) + " " + figure(*measured) + unit + " > " + figure(*limit) + unit);
  };
  bound("overshoot", m.overshoot_pct, e.overshoot_pct_max, " %", "not measured");
  bound("rise time", m.rise_time_s, e.rise_time_s_max, " s", "never (the output never crossed 90 %)");
  bound("settling time", m.settling_time_s, e.settling_time_s_max, " s", "never (still outside the 2 % band at the end)");
  bound("steady error", m.steady_error, e.steady_error_max, "", "not measured");
  return why;
}

int suite_run::passed() const {
  return static_cast<int>(std::count_if(cases.begin(), cases.end(), [](const case_result& c) { return c.status == "passed"; }));
}
int suite_run::failed() const {
  return static_cast<int>(std::count_if(cases.begin(), cases.end(), [](const case_result& c) { return c.status == "failed"; }));
}
int suite_run::errors() const {
  return static_cast<int>(std::count_if(cases.begin(), cases.end(), [](const case_result& c) { return c.status == "error"; }));
}
std::string suite_run::firmware_ids() const {
  std::vector<std::string> ids;
  for (const auto& c : cases)
    if (std::find(ids.begin(), ids.end(), c.firmware_id) == ids.end()) ids.push_back(c.firmware_id);
  std::string out;
  for (const auto& id : ids) out += (out.empty() ? "" : ",") + id;
  return out;
}

suite_run run_suite(const suite& s, const run_options& o, const std::atomic<bool>& stop) {
  const auto started = steady_clock::now();
  suite_run out;
  out.suite = s.name;
  std::vector<std::size_t> order = o.cases;
  if (order.empty())
    for (std::size_t i = 0; i < s.cases.size(); ++i) order.push_back(i);
  std::vector<std::optional<case_result>> slots(order.size());
  std::atomic<std::size_t> next{0};
  std::atomic<bool> any_stopped{false};
  std::mutex report;
  auto work = [&](const std::string& rig_id) {
    // One link per rig, the cases taken as they come: a slow case on one rig
    // does not hold up the others.
    std::unique_ptr<case_runner> runner;
    std::string firmware;
    std::string open_error;
    try {
      runner = std::make_unique<case_runner>(o.in_process ? rig_endpoint(o.in_process) : rig_endpoint(o.lcm_url),
                                             rig_id, stop);
      firmware = o.firmware_id.empty() ? runner->firmware_id() : o.firmware_id;
      if (firmware.empty()) firmware = "unknown";
      if (!o.expected_preset.empty()) {
        const std::string preset = runner->plant_preset();
        if (!preset.empty() && preset != o.expected_preset) {
          open_error = "rig " + rig_id + ": its plant is preset '" + preset + "', the suite is written for '" +
                       o.expected_preset + "'";
          runner.reset();
        }
      }
    } catch (const std::exception& e) {
      open_error = std::string("rig ") + rig_id + ": " + e.what();
    }
    for (;;) {
      if (stop.load()) {
        any_stopped = true;
        return;
      }
      const std::size_t k = next.fetch_add(1);
      if (k >= order.size()) return;
      case_result r;
      if (runner) {
        r = runner->run(s.cases[order[k]], order[k]);
      } else {
        r.index = order[k], r.name = s.cases[order[k]].name, r.loop = s.cases[order[k]].loop, r.rig_id = rig_id;
        r.status = "error", r.reason = open_error;
      }
      r.firmware_id = firmware.empty() ? "unknown" : firmware;
      if (runner && runner->stopped()) any_stopped = true;
      std::lock_guard lock(report);
      if (o.on_result) o.on_result(r);
      slots[k] = std::move(r);
    }
  };
  std::vector<std::thread> threads;
  for (const auto& id : o.rig_ids) threads.emplace_back(work, id);
  for (auto& t : threads) t.join();
  for (auto& r : slots)
    if (r) out.cases.push_back(std::move(*r));
  std::sort(out.cases.begin(), out.cases.end(), [](const case_result& a, const case_result& b) { return a.index < b.index; });
  out.stopped = any_stopped.load() || out.cases.size() < order.size();
  out.duration_s = duration<double>(steady_clock::now() - started).count();
  return out;
}

json report_json(const suite_run& run) {
  json cases = json::array();
  for (const auto& c : run.cases)
    cases.push_back({{"name", c.name},
                     {"index", c.index},
                     {"loop", c.loop},
                     {"status", c.status},
                     {"measured", c.measured.to_json()},
                     {"reason", c.reason},
                     {"rig_id", c.rig_id},
                     {"firmware_id", c.firmware_id},
                     {"gains", c.gains},
                     {"injected_faults", c.injected_faults},
                     {"de_energised", c.de_energised},
                     {"duration_s", c.duration_s}});
  return {{"suite", run.suite},
          {"firmware_id", run.firmware_ids()},
          {"counts", {{"tests", run.cases.size()}, {"passed", run.passed()}, {"failed", run.failed()}, {"errors", run.errors()}}},
          {"stopped", run.stopped},
          {"duration_s", run.duration_s},
          {"cases", cases}};
}

}  // namespace relayrig::rig::accept
