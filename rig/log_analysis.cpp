#include "rig/log_analysis.hpp"

#include <lcm/eventlog.h>
#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <numbers>
#include <optional>
#include <set>
#include <vector>

#include <fmt/core.h>

#include "bus/auth.hpp"
#include "bus/codec.hpp"
#include "bus/contract.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"
#include "rig/campaign.hpp"
#include "rig/campaign_json.hpp"
#include "rig/campaign_results.hpp"
#include "rig/cascade.hpp"
#include "rig/relay_point.hpp"
#include "tuner/campaign.hpp"

namespace relayrig::rig {
namespace {

using json = nlohmann::json;
namespace ch = bus::channel_name;

struct logged_message {
  std::int64_t utime;
  std::string channel;
  std::vector<std::uint8_t> data;
};

// Every event of an LCM log, in order. A log whose last event is cut short
// (the writer was killed, the file copied while written) or that holds bytes
// after its last whole event is refused: what is missing cannot be told.
std::vector<logged_message> read_log(const std::string& path) {
  struct stat st{};
  if (::stat(path.c_str(), &st) != 0)
    throw recording_error("'" + path + "': cannot read the log: " + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) throw recording_error("'" + path + "': cannot read the log: not a regular file");
  if (st.st_size == 0) throw recording_error("'" + path + "': the log is empty (0 bytes)");
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "r");
  if (!log) throw recording_error("'" + path + "': cannot read the log: " + std::strerror(errno));
  std::vector<logged_message> out;
  std::int64_t end_of_last = 0;
  while (lcm_eventlog_event_t* e = lcm_eventlog_read_next_event(log)) {
    const auto* d = static_cast<const std::uint8_t*>(e->data);
    out.push_back({e->timestamp, std::string(e->channel, static_cast<std::size_t>(e->channellen)),
                   std::vector<std::uint8_t>(d, d + e->datalen)});
    lcm_eventlog_free_event(e);
    end_of_last = ftello(log->f);
  }
  lcm_eventlog_destroy(log);
  if (out.empty())
    throw recording_error("'" + path + "': not an LCM log: no event in its " + std::to_string(st.st_size) +
                          " bytes (expected the file of rig tune --record-log, lcm-logger's format)");
  if (end_of_last != st.st_size)
    throw recording_error("'" + path + "': truncated: its last whole event (" + std::to_string(out.size()) +
                          ") ends at byte " + std::to_string(end_of_last) + " of " + std::to_string(st.st_size) +
                          " (an event cut short: the log was not closed by its recorder)");
  return out;
}

// "RIG.<id>.<NAME>" -> (id, NAME); ids hold no dots (bus::valid_rig_id).
bool split_channel(const std::string& channel, std::string& rig, std::string& name) {
  if (channel.rfind("RIG.", 0) != 0) return false;
  const auto last = channel.rfind('.');
  if (last <= 4) return false;
  rig = channel.substr(4, last - 4);
  name = channel.substr(last + 1);
  return true;
}

// One test on the rig (a relay test or a validation step) as the log holds it:
// the controller's first acceptance of the command, and its record.
struct logged_test {
  std::string rig_id;
  std::size_t order = 0;  // of its acknowledgement in the log
  ctrl_ack_t ack{};
  tuner::relay_record record;
  std::int64_t first_step = 0;
  double sample_time_s = 0.0;
  bool done = false;
  std::string error;  // why the record is not whole in the log
  std::optional<ground_truth_t> truth;
  std::optional<plant_status_t> status;
  bool relay() const { return ack.applied.mode == ctrl_command_t::MODE_RELAY; }
  bool step() const { return ack.applied.mode == ctrl_command_t::MODE_STEP; }
};

// A campaign's own event (tuning_event_t) where the analysis needs one.
struct logged_event {
  std::string rig_id;
  std::size_t order = 0;
  std::string campaign_id, kind;
  int point = -1;
  json payload;
};

struct parsed_log {
  std::vector<logged_test> tests;
  std::vector<logged_event> events;
  std::set<std::string> channels;
  bool bus_key = false;               // records checked with this process's bus key (--bus-key)
  bus::auth_refusals records_refused;  // records the key refused, by kind: never analysed
};

// The same block checks as the live campaign's (rig/rig_link.hpp, on_record).
void add_block(logged_test& t, const test_record_t& r) {
  if (t.done) return;
  if (r.count < 1 || r.count > 64) {
    t.error = "test record: block count " + std::to_string(r.count) + ", expected 1..64";
    t.done = true;
    return;
  }
  if (t.record.plant_output.empty()) {
    t.first_step = r.first_step;
    t.sample_time_s = r.sample_time_s;
  } else {
    const auto expected = t.first_step + static_cast<std::int64_t>(t.record.plant_output.size());
    if (r.first_step != expected && t.error.empty())
      t.error = "test record: block starts at step " + std::to_string(r.first_step) + ", expected " +
                std::to_string(expected) + " (a block is not in the log)";
  }
  for (int i = 0; i < r.count; ++i) {
    t.record.relay_output.push_back(r.relay_output[i]);
    t.record.relay_input.push_back(r.relay_input[i]);
    t.record.plant_input.push_back(r.loop_input[i]);
    t.record.plant_output.push_back(r.loop_output[i]);
  }
  if (r.last_block) {
    t.done = true;
    if (t.error.empty() && static_cast<std::int64_t>(t.record.plant_output.size()) != t.ack.applied.record_samples)
      t.error = "test record: " + std::to_string(t.record.plant_output.size()) + " of " +
                std::to_string(t.ack.applied.record_samples) + " samples in the log (a block is not in it)";
  }
}

parsed_log parse(const std::vector<logged_message>& messages) {
  parsed_log out;
  std::map<std::pair<std::string, std::int64_t>, std::size_t> test_of;  // (rig, request id) -> test
  std::map<std::string, ground_truth_t> truth;
  std::map<std::string, plant_status_t> status;
  // With a bus key, a record is taken only as the live campaign takes it: signed
  // with the key, fresh at the time it was logged, never a replay (bus/auth.hpp).
  // The recorder keeps every datagram it heard, a forger's too.
  std::optional<bus::auth_verifier> verifier;
  if (const auto key = bus::process_bus_key()) verifier.emplace(key), out.bus_key = true;
  for (std::size_t i = 0; i < messages.size(); ++i) {
    const auto& m = messages[i];
    out.channels.insert(m.channel);
    std::string rig, name;
    if (!split_channel(m.channel, rig, name)) continue;
    const void* data = m.data.data();
    const std::size_t size = m.data.size();
    if (name == ch::kCtrlAck) {
      ctrl_ack_t a{};
      if (bus::decode(data, size, a) != bus::decode_status::ok || !a.accepted) continue;
      const bool test = (a.applied.mode == ctrl_command_t::MODE_RELAY || a.applied.mode == ctrl_command_t::MODE_STEP) &&
                        a.applied.record_samples > 0;
      // A lease renewal is answered again under the same request id: one test.
      if (!test || test_of.count({rig, a.request_id})) continue;
      test_of[{rig, a.request_id}] = out.tests.size();
      logged_test t;
      t.rig_id = rig;
      t.order = i;
      t.ack = a;
      out.tests.push_back(std::move(t));
    } else if (name == ch::kTestRecord) {
      if (verifier && verifier->check(m.channel.c_str(), m.data.data(), size, m.utime) != bus::auth_verdict::ok) continue;
      test_record_t r{};
      if (bus::decode(data, size, r) != bus::decode_status::ok) continue;
      const auto it = test_of.find({rig, r.request_id});
      if (it == test_of.end()) continue;
      logged_test& t = out.tests[it->second];
      add_block(t, r);
      if (t.done && !t.truth && truth.count(rig)) t.truth = truth[rig];
      if (t.done && !t.status && status.count(rig)) t.status = status[rig];
    } else if (name == ch::kGroundTruth) {
      ground_truth_t g{};
      if (bus::decode(data, size, g) == bus::decode_status::ok) truth[rig] = g;
    } else if (name == ch::kPlantStatus) {
      plant_status_t s{};
      if (bus::decode(data, size, s) == bus::decode_status::ok) status[rig] = s;
    } else if (name == ch::kEvents) {
      tuning_event_t e{};
      if (bus::decode(data, size, e) != bus::decode_status::ok) continue;
      if (e.kind != "campaign_started" && e.kind != "experiment_started" && e.kind != "campaign_finished") continue;
      out.events.push_back({rig, i, e.campaign_id, e.kind, e.point_index, json::parse(e.payload_json, nullptr, false)});
    }
  }
  if (verifier) out.records_refused = verifier->refusals();
  for (auto& t : out.tests) {
    if (!t.done && t.error.empty())
      t.error = "test record: the log ends before its last block (" + std::to_string(t.record.plant_output.size()) +
                " of " + std::to_string(t.ack.applied.record_samples) + " samples)";
    if (!t.truth && truth.count(t.rig_id)) t.truth = truth[t.rig_id];
    if (!t.status && status.count(t.rig_id)) t.status = status[t.rig_id];
  }
  return out;
}

// The campaign engine's runner over a log (tuner/campaign.hpp, "experiment-
// runner seam"): the k-th point's relay test is the last one after the
// campaign's k-th experiment_started event (the ones before it were repeated
// for a gap in their record, as the live campaign counts), and a design's
// validation is the next step test in that point's tests run with its gains.
class recorded_relay_runner {
 public:
  using point = bus_relay_point;
  using validation = step_validation;

  recorded_relay_runner(const campaign_request& request, std::map<int, std::vector<const logged_test*>> tests_of_point)
      : request_(request), tests_(std::move(tests_of_point)) {}

  bus_relay_point identify(int delay) {
    bus_relay_point p;
    p.index = next_index_++;
    p.delay_samples = delay;
    p.estimator = request_.estimator == "df" ? tuner::nyquist_estimator::describing_function
                                             : tuner::nyquist_estimator::fourier;
    const logged_test* relay = nullptr;
    int relays = 0;
    for (const logged_test* t : tests_[p.index])
      if (t->relay()) relay = t, ++relays;
    step_cursor_ = 0;
    if (!relay) {
      p.analysis.failure_reason = "no relay test of this point in the log";
      return p;
    }
    p.experiment_retries = relays - 1;
    p.filter_tc_s = relay->ack.applied.relay_filter_tc_s;
    p.sample_time_s = relay->sample_time_s > 0 ? relay->sample_time_s
                      : request_.loop == "speed" ? relay->ack.speed_sample_time_s
                                                 : relay->ack.current_sample_time_s;
    if (relay->ack.applied.relay_delay_samples != delay) {
      p.analysis.failure_reason = fmt::format("the log's relay test of this point ran with delay {}, the request's is {}",
                                              relay->ack.applied.relay_delay_samples, delay);
      return p;
    }
    if (!relay->error.empty()) {
      p.analysis.failure_reason = "in the log: " + relay->error;
      return p;
    }
    identify_relay_test(p, request_, relay->record, relay->truth, relay->status ? &*relay->status : nullptr, relay->ack);
    band_.add(p);
    return p;
  }

  const tuner::true_loop* truth(const bus_relay_point& p) const { return p.truth_loop.get(); }
  bool predict_step() const { return true; }

  std::optional<step_validation> validate(const bus_relay_point& p, const bus_design& d) {
    const bool speed = request_.loop == "speed";
    auto ran_with = [&](const logged_test& t) {
      const auto& a = t.ack.applied;
      return t.step() && (speed ? a.speed_kp == d.design.gains.kp && a.speed_ki == d.design.gains.ki
                                : a.current_kp == d.design.gains.kp && a.current_ki == d.design.gains.ki);
    };
    const auto& tests = tests_[p.index];
    while (step_cursor_ < tests.size() && !ran_with(*tests[step_cursor_])) ++step_cursor_;
    const logged_test* used = nullptr;
    // A step repeated for a gap in its record: the last one counts.
    while (step_cursor_ < tests.size() && ran_with(*tests[step_cursor_])) used = tests[step_cursor_++];
    if (!used || !used->error.empty()) return std::nullopt;
    tuner::relay_record about = used->record;
    if (speed)
      for (double& y : about.plant_output) y -= request_.speed_rad_s;  // the step about w_0
    return measure_validation(request_, about, used->ack.applied.step_amplitude, p.sample_time_s, d);
  }

  const identified_band& band() const { return band_; }

 private:
  const campaign_request& request_;
  std::map<int, std::vector<const logged_test*>> tests_;
  int next_index_ = 0;
  std::size_t step_cursor_ = 0;
  identified_band band_;
};

struct collect_points {
  json& points;
  void identified(const bus_relay_point&) {}
  void designed(const bus_relay_point&, const bus_design&) {}
  void validated(const bus_relay_point&, const bus_design&) {}
  void finished(const bus_campaign_point& pt) { points.push_back(finished_point_json(pt)); }
};

json analyze_campaign(const std::string& path, const parsed_log& log, const logged_event& start,
                      std::size_t end_order) {
  campaign_request req;
  try {
    if (!start.payload.is_object() || !start.payload.contains("request"))
      throw std::invalid_argument("request: missing from its campaign_started event");
    req = campaign_request::from_json(start.payload.at("request"));
  } catch (const std::invalid_argument& e) {
    throw recording_error("'" + path + "': campaign " + start.campaign_id + ": " + e.what());
  }
  // Its points' tests: after its k-th experiment_started event, before the next (or its end).
  std::map<int, std::vector<const logged_test*>> tests_of_point;
  std::vector<std::pair<std::size_t, int>> starts;  // (order, point)
  for (const auto& e : log.events)
    if (e.rig_id == start.rig_id && e.campaign_id == start.campaign_id && e.kind == "experiment_started" &&
        e.order > start.order && e.order < end_order)
      starts.emplace_back(e.order, e.point);
  for (const auto& t : log.tests) {
    if (t.rig_id != start.rig_id || t.order < start.order || t.order >= end_order) continue;
    int point = -1;
    for (const auto& [order, k] : starts)
      if (order < t.order) point = k;
    if (point >= 0) tests_of_point[point].push_back(&t);
  }
  recorded_relay_runner runner(req, tests_of_point);
  const tuner::campaign_grid grid{req.delays_samples, req.phase_margins_deg,
                                  req.estimator == "df" ? tuner::nyquist_estimator::describing_function
                                                        : tuner::nyquist_estimator::fourier,
                                  req.validate, true};
  campaign_outcome out;
  out.campaign_id = start.campaign_id;
  const auto table = tuner::run_relay_campaign(runner, grid, collect_points{out.points});
  out.model = table.model;
  out.designs = design_summaries(table);
  for (const auto& pt : table.points)
    if (const auto f = pt.identification.estimate(tuner::nyquist_estimator::fourier)) out.fourier_points.push_back(*f);
  out.truth_nyquist = runner.band().truth_curve();
  out.run_id = start.payload.value("run_id", std::int64_t{0});
  out.status = "not finished in the log";
  for (const auto& e : log.events)
    if (e.rig_id == start.rig_id && e.campaign_id == start.campaign_id && e.kind == "campaign_finished" &&
        e.payload.is_object()) {
      out.status = e.payload.value("status", std::string("unknown"));
      out.error = e.payload.value("error", std::string());
      if (e.payload.contains("losses")) out.losses = e.payload["losses"];
    }
  json j = campaign_output_json(req, out, selection_rule{}, 0.0);
  j.erase("wall_time_s");
  j.erase("de_energised");  // the campaign's confirmations are its own; the log holds the messages, not its verdict
  j["rig_id"] = start.rig_id;
  j["request"] = req.to_json();
  int relay_tests = 0, step_tests = 0;
  for (const auto& [k, tests] : tests_of_point)
    for (const auto* t : tests) (t->relay() ? relay_tests : step_tests) += 1;
  j["tests_in_log"] = {{"relay", relay_tests}, {"step", step_tests}};
  return j;
}

std::string number(const json& v, const char* format = "{:.6g}") {
  return v.is_number() ? fmt::format(fmt::runtime(format), v.get<double>()) : std::string("-");
}

}  // namespace

json analyze_recording(const std::string& path) {
  const std::vector<logged_message> messages = read_log(path);
  const parsed_log log = parse(messages);
  const bool any_relay = std::any_of(log.tests.begin(), log.tests.end(), [](const logged_test& t) { return t.relay(); });
  if (!any_relay) {
    std::string channels;
    int n = 0;
    for (const auto& c : log.channels)
      if (n++ < 8) channels += (channels.empty() ? "" : ", ") + c;
    if (log.channels.size() > 8) channels += ", ...";
    throw recording_error("'" + path + "': no relay test in the log (" + std::to_string(messages.size()) +
                          " events on " + channels + "): expected the recording of a tuning campaign "
                          "(rig tune --record-log), whose relay tests' records (RECORD) and acknowledgements "
                          "(CTRL_ACK) it holds");
  }
  std::vector<const logged_event*> starts;
  for (const auto& e : log.events)
    if (e.kind == "campaign_started") starts.push_back(&e);
  if (starts.empty())
    throw recording_error("'" + path + "': relay tests but no campaign_started event (EVENTS) in the log: the "
                          "recording began after its campaign did, and the request (the phase margins, the "
                          "estimator) is not known");
  json campaigns = json::array();
  for (std::size_t i = 0; i < starts.size(); ++i) {
    // A campaign's tests end where the next campaign on its rig starts (a cascade's stages).
    std::size_t end = messages.size();
    for (std::size_t k = i + 1; k < starts.size(); ++k)
      if (starts[k]->rig_id == starts[i]->rig_id) {
        end = starts[k]->order;
        break;
      }
    campaigns.push_back(analyze_campaign(path, log, *starts[i], end));
  }
  json out{{"log", path}, {"events", messages.size()}, {"campaigns", campaigns}};
  if (log.bus_key) out["bus_auth"] = {{"key", true}, {"records_refused", json::parse(bus::auth_refusals_json(log.records_refused))}};
  return out;
}

std::string analysis_text(const json& a) {
  std::string out = fmt::format("{}: {} events, {} campaign(s)\n", a.value("log", ""), a.value("events", 0),
                                a["campaigns"].size());
  if (a.contains("bus_auth"))
    out += fmt::format("bus key: records refused {}\n", a["bus_auth"]["records_refused"].dump());
  for (const auto& c : a["campaigns"]) {
    out += fmt::format("\ncampaign {} on rig {} (loop {}, status {}): {} points\n", c.value("campaign_id", ""),
                       c.value("rig_id", ""), c["request"].value("loop", ""), c.value("status", ""), c["points"].size());
    out += fmt::format("  {:>2} {:>5} {:>9} {:>11} {:>10} {:>9} {:>10} {:>9}  designs (PM deg: kp, ki)\n", "#", "delay",
                       "period", "omega", "df |G|", "df arg", "fourier|G|", "four arg");
    for (const auto& p : c["points"]) {
      std::string designs;
      if (p.contains("designs"))
        for (const auto& d : p["designs"])
          designs += fmt::format("{}{}: {}, {}", designs.empty() ? "" : "; ", number(d["phase_margin_deg"], "{:g}"),
                                 number(d.value("kp", json())), number(d.value("ki", json())));
      if (!p.contains("df")) designs = p.value("status", "");
      out += fmt::format("  {:>2} {:>5} {:>9} {:>11} {:>10} {:>9} {:>10} {:>9}  {}\n", p.value("index", 0),
                         p.value("delay_samples", 0), number(p.value("period_samples", json()), "{:.2f}"),
                         number(p.value("omega_rad_s", json())), number(p.contains("df") ? p["df"]["magnitude"] : json()),
                         number(p.contains("df") ? p["df"]["phase"] : json()),
                         number(p.contains("fourier") ? p["fourier"]["magnitude"] : json()),
                         number(p.contains("fourier") ? p["fourier"]["phase"] : json()), designs);
    }
    if (c.contains("chosen") && !c["chosen"].empty()) out += "  chosen: " + c["chosen"].dump() + "\n";
  }
  return out;
}

}  // namespace relayrig::rig
