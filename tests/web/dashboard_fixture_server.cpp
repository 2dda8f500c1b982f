// A stand-in for `rig serve` that serves the dashboard with fixture data, for the
// headless-browser test and for looking at the dashboard without a rig. Its runs
// are kept in a real (in-memory) run store and every reply and frame is built by
// dashboard/frames.hpp, as the back end's are (docs/web.md):
//
//   dashboard_fixture_server [--port N] [--static DIR] [--seconds S]
//
// Prints "listening http://127.0.0.1:PORT/" once bound, then runs until SIGINT,
// SIGTERM or S seconds (default 600). The data are computed from a first-order
// current-loop plant P(s) = K e^{-s T_d} / (T s + 1) sampled at T_s = 80 us (the
// numbers are plausible, not the tuner's: this executable tests the web layer).
#include <atomic>
#include <cmath>
#include <complex>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "dashboard/design_view.hpp"
#include "dashboard/frames.hpp"
#include "dashboard/history_view.hpp"
#include "rig/cascade.hpp"
#include "store/run_store.hpp"
#include "web/server.hpp"
#include "web/static_files.hpp"

namespace {

using json = nlohmann::json;
using cplx = std::complex<double>;
constexpr double pi = std::numbers::pi;

std::atomic<bool> stop_requested{false};
extern "C" void on_signal(int) { stop_requested.store(true); }

// The fixture plant: R = 0.5 ohm, L = 2 mH, converter and sampling delay 1.5 T_s.
struct fixture_plant {
  double gain_a_per_v = 2.0;     // K = 1/R [A/V]
  double time_constant_s = 4e-3; // T = L/R [s]
  double sample_time_s = 80e-6;  // T_s [s]
  double dead_time_s = 1.5 * 80e-6;
  cplx response(double omega_rad_s) const {
    return gain_a_per_v * std::exp(cplx(0, -omega_rad_s * dead_time_s)) / cplx(1.0, omega_rad_s * time_constant_s);
  }
};

constexpr double kStepAmplitudeA = 2.0;  // [A] the validation step of the fixture's designs

json polar_json(cplx value) { return {{"magnitude", std::abs(value)}, {"phase", std::arg(value)}}; }

// PI through an identified point (docs/method.md "Errata", seed 1 eqs. 16-17 generalised).
bool design_pi(cplx point, double omega, double margin_rad, double& kp, double& ti) {
  double phase = std::arg(point);
  if (phase > 0) phase -= 2 * pi;
  if (!(phase > -pi + margin_rad && phase < -pi / 2 + margin_rad)) return false;
  ti = std::tan(margin_rad - phase - pi / 2) / omega;
  kp = ti * omega / (std::abs(point) * std::sqrt(1 + ti * omega * ti * omega));
  return true;
}

// Closed-loop step of the PI on the sampled plant, ZOH, with the dead time in samples.
json step_response(const fixture_plant& p, double kp, double ti) {
  const double a = std::exp(-p.sample_time_s / p.time_constant_s);
  const int delay = static_cast<int>(std::lround(p.dead_time_s / p.sample_time_s));
  std::vector<double> u_history(static_cast<std::size_t>(delay) + 1, 0.0);
  double y = 0, integral = 0;
  json t = json::array(), out = json::array();
  for (int k = 0; k < 150; ++k) {
    t.push_back(k * p.sample_time_s);
    out.push_back(y);
    const double e = 1.0 - y;
    integral += e * p.sample_time_s;
    const double u = kp * (e + integral / ti);
    u_history.insert(u_history.begin(), u);
    u_history.pop_back();
    y = a * y + p.gain_a_per_v * (1 - a) * u_history.back();
  }
  return {{"t_s", t}, {"y", out}};
}

json bode_of_loop(const fixture_plant& p, double kp, double ti) {
  json f = json::array(), mag = json::array(), phase = json::array();
  double unwrap = 0, last = 0;
  for (int i = 0; i <= 120; ++i) {
    const double hz = 10.0 * std::pow(10.0, i * (std::log10(6000.0 / 10.0) / 120));
    const double w = 2 * pi * hz;
    const cplx loop = kp * (1.0 + 1.0 / (cplx(0, w) * ti)) * p.response(w);
    double ph = std::arg(loop);
    if (i > 0) {
      while (ph + unwrap - last > pi) unwrap -= 2 * pi;
      while (ph + unwrap - last < -pi) unwrap += 2 * pi;
    }
    last = ph + unwrap;
    f.push_back(hz);
    mag.push_back(20 * std::log10(std::abs(loop)));
    phase.push_back(last * 180 / pi);
  }
  return {{"freq_hz", f}, {"mag_db", mag}, {"phase_deg", phase}};
}

// The runs of a real run store (in memory), stored as rig/campaign.cpp stores them: a
// point per inserted delay with one design per phase margin, the first design's
// figures at the top, the first design's curves on the first point.
struct fixture_data {
  std::vector<relayrig::dashboard::rig_seen> rigs;
  relayrig::store::run_store store{":memory:"};
  int next_campaign = 4;
};

void fill_fixture(fixture_data& d) {
  d.rigs = {{"bench-1", "plantsim", 1, true, "hil-01", 4211, "lockstep", 0.4, {}},
            {"bench-1", "ctrl", 1, true, "hil-01", 4215, "relay_test", 0.3, {}},
            {"bench-2", "ctrl", 0, false, "hil-02", 977, "disabled", 7.9, {}}};
  const std::vector<int> periods = {16, 24, 32, 40};
  const std::vector<double> margins = {45, 60};
  for (int run = 1; run <= 3; ++run) {
    // Run 1 is an older firmware's, one sample more of delay (2.5 T_s): its points lie further round,
    // its point 0 reaches neither margin, for the page's run-versus-run overlay.
    fixture_plant plant;
    if (run == 1) plant.dead_time_s = 2.5 * plant.sample_time_s;
    json truth = json::array();
    for (int i = 0; i <= 200; ++i) {
      const double w = 2 * pi * 20.0 * std::pow(10.0, i * std::log10(6250.0 / 20.0) / 200);
      const cplx g = plant.response(w);
      truth.push_back({g.real(), g.imag()});
    }
    // Run 3 is still running, on the speed loop (its numbers are the current loop's: the web layer is tested).
    const std::string loop = run == 3 ? "speed" : "current_q";
    const json request{{"rig_id", "bench-1"}, {"loop", loop}, {"delays_samples", {0, 2, 4, 6}}, {"phase_margins_deg", margins}};
    const auto id = d.store.begin_run({"c-" + std::to_string(run), "bench-1", loop, "first_order", request});
    for (std::size_t k = 0; k < periods.size(); ++k) {
      const int index = static_cast<int>(k);
      const double omega = 2 * pi / (periods[k] * plant.sample_time_s);
      const cplx g = plant.response(omega);
      const cplx df = std::polar(std::abs(g) * 1.32, std::arg(g) + 0.04);      // DF overestimates |P|
      const cplx fourier = std::polar(std::abs(g) * 1.004, std::arg(g) - 0.002);  // first harmonic: near exact
      json point = {{"index", index}, {"delay_samples", 2 * index}, {"filter_tc_s", plant.sample_time_s / 0.3},
                    {"sample_time_s", plant.sample_time_s}, {"experiment_retries", 0}, {"omega_rad_s", omega},
                    {"period_samples", periods[k]}, {"amplitude", 0.1}, {"df", polar_json(df)},
                    {"fourier", polar_json(fourier)}, {"truth", polar_json(g)}, {"status", "identified"}};
      json designs = json::array();
      int reachable = 0;
      for (double pm : margins) {
        double kp = 0, ti = 0;
        if (!design_pi(fourier, omega, pm * pi / 180, kp, ti)) {
          designs.push_back({{"phase_margin_deg", pm}, {"status", "margin unreachable"}});
          continue;
        }
        designs.push_back({{"phase_margin_deg", pm}, {"kp", kp}, {"ki", kp / ti}, {"ti", ti},
                           {"achieved_phase_margin_deg", pm - 0.3}, {"bandwidth_hz", omega / (2 * pi) * 0.8},
                           {"validation", {{"overshoot_pct", 100 * std::exp(-pm / 19.0)}, {"rise_time_s", 3e-4},
                                           {"settling_time_s", 1e-3}, {"final_error", 0.0}, {"iae", 1e-4}, {"ise", 1e-6},
                                           {"step_amplitude", kStepAmplitudeA}}}});
        // The step test's record, numbered as rig/campaign.cpp numbers them (point * 100 + its reachable design).
        json measured = json::array();
        const json step = step_response(plant, kp, ti);
        for (const auto& y : step["y"]) measured.push_back(kStepAmplitudeA * y.get<double>());
        d.store.add_record(id, index * 100 + reachable++, "step",
                           {{"sample_time_s", plant.sample_time_s}, {"loop_output", measured}, {"loop_input", json::array()}});
        if (k == 0 && designs.size() == 1) {
          point["bode"] = bode_of_loop(plant, kp, ti);
          point["step"] = step_response(plant, kp, ti);
        }
      }
      const json& first = designs[0];
      for (const char* key : {"phase_margin_deg", "kp", "ki", "ti", "achieved_phase_margin_deg", "bandwidth_hz"})
        if (first.contains(key)) point[key] = first[key];
      if (first.contains("validation")) point["overshoot_pct"] = first["validation"]["overshoot_pct"];
      point["designs"] = designs;
      d.store.add_point(id, index, point);
    }
    // The finished runs also have seed 2's designs (rig/campaign.hpp, lambert_w): one stepped on the rig, one that failed.
    json pole_placement = json::array();
    if (run != 3) {
      pole_placement.push_back({{"method", "lambert_w"}, {"zeta", 1.0}, {"omega_n_dead_time", 0.3},
                                {"omega_n_rad_s", 2500.0}, {"dominant", true}, {"kp", 6.0}, {"ki", 6718.0},
                                {"ti", 6.0 / 6718.0}, {"achieved_phase_margin_deg", 53.3}, {"bandwidth_hz", 480.0},
                                {"predicted", {{"stable", true}, {"overshoot_pct", 19.5}, {"rise_time_s", 2.9e-4},
                                               {"settling_time_s", 2.4e-3}}},
                                {"model_predicted", {{"stable", true}, {"phase_margin_deg", 53.2}, {"overshoot_pct", 19.7},
                                                     {"rise_time_s", 2.9e-4}, {"settling_time_s", 2.5e-3}}},
                                {"validation", {{"overshoot_pct", 20.8}, {"rise_time_s", 2.9e-4}, {"settling_time_s", 2.6e-3},
                                                {"final_error", 0.0}, {"iae", 1e-4}, {"ise", 1e-6}}},
                                {"delay_samples", 6}});
      pole_placement.push_back({{"method", "lambert_w"}, {"zeta", 1.0}, {"omega_n_rad_s", 9000.0},
                                {"failure", "no dominant solution"}});
    }
    if (run != 3)
      d.store.finish_run(id, "finished",
                         {{"status", "finished"}, {"error", ""}, {"truth_nyquist", truth}, {"pole_placement", pole_placement}});
  }
}

// An acceptance suite run on three firmware builds, the last of which regresses one
// case (rig accept --store): the dashboard's regression trend.
void fill_acceptance(fixture_data& d) {
  const char* builds[] = {"relayrig-0.1.0+a1b2c3d", "relayrig-0.1.0+e4f5a6b", "relayrig-0.1.0+c7d8e9f+defect-gain"};
  for (int b = 0; b < 3; ++b) {
    const auto id = d.store.begin_acceptance("ema-current-loops", builds[b], json::object());
    const bool defect = b == 2;
    d.store.add_acceptance_result(
        id, {0, "current_d step", "current_d", "bench-1", builds[b], "2026-01-0" + std::to_string(b + 1) + "T10:00:00Z",
             defect ? "failed" : "passed", defect ? "overshoot 31.4 % > 25 %" : "",
             {{"overshoot_pct", defect ? 31.4 : 9.8 + b}, {"rise_time_s", 3.1e-4 - 1e-5 * b}, {"achieved_phase_margin_deg", 59.1 - b}}});
    d.store.add_acceptance_result(
        id, {1, "current_q step", "current_q", "bench-1", builds[b], "2026-01-0" + std::to_string(b + 1) + "T10:01:00Z",
             "passed", "", {{"overshoot_pct", 10.2}, {"rise_time_s", 3.0e-4}}});
    d.store.finish_acceptance(id, defect ? "failed" : "passed", json::object());
  }
}

relayrig::tuning_event_t tuning_event(const std::string& campaign_id, int point_index, const std::string& kind,
                                      const json& payload) {
  relayrig::tuning_event_t e{};
  e.campaign_id = campaign_id;
  e.point_index = point_index;
  e.kind = kind;
  e.payload_json = payload.dump();
  return e;
}

// The relay experiment of seed 1 Fig. 5 on the sampled plant, for the live scope.
class relay_scope {
 public:
  // The next block of the test record (at most 64 samples, as test_record_t carries them).
  relayrig::test_record_t next_block(int samples) {
    const double a = std::exp(-plant_.sample_time_s / plant_.time_constant_s);
    relayrig::test_record_t r{};
    r.request_id = 1;
    r.first_step = static_cast<std::int64_t>(step_);
    r.count = samples;
    r.sample_time_s = plant_.sample_time_s;
    for (int i = 0; i < samples; ++i, ++step_) {
      // e = r - y, delayed by 4 samples, filtered (Tustin, T_f = T_s/0.3).
      delayed_.insert(delayed_.begin(), -y_);
      delayed_.pop_back();
      const double c = plant_.sample_time_s / (2 * (plant_.sample_time_s / 0.3));
      const double e = delayed_.back();
      filtered_ = ((1 - c) * filtered_ + c * (e + last_e_)) / (1 + c);
      last_e_ = e;
      const double u = filtered_ >= 0 ? relay_amplitude_v_ : -relay_amplitude_v_;
      y_ = a * y_ + plant_.gain_a_per_v * (1 - a) * last_u_;
      last_u_ = u;
      r.relay_output[i] = u;
      r.relay_input[i] = filtered_;
      r.loop_input[i] = u;
      r.loop_output[i] = y_;
    }
    return r;
  }
  std::uint64_t step() const { return step_; }

 private:
  fixture_plant plant_;
  double relay_amplitude_v_ = 10.0;
  std::vector<double> delayed_ = std::vector<double>(5, 0.0);
  double filtered_ = 0, last_e_ = 0, y_ = 0, last_u_ = 0;
  std::uint64_t step_ = 0;
};

std::string campaign_error(const json& body, const std::vector<relayrig::dashboard::rig_seen>& rigs);

// A cascade is checked by the back end's own parser (rig/cascade.hpp), as rig serve does.
std::string cascade_error(const json& body) {
  try {
    relayrig::rig::cascade_request::from_json(body);
    return "";
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
}

std::string campaign_error(const json& body, const std::vector<relayrig::dashboard::rig_seen>& rigs) {
  auto field_error = [](const std::string& field, const std::string& expected, const json& got) {
    return field + ": expected " + expected + ", got " + (got.is_null() ? std::string("nothing") : got.dump());
  };
  if (!body.is_object()) return field_error("body", "a JSON object", body);
  const json rig = body.value("rig_id", json());
  bool known = false;
  for (const auto& r : rigs) known = known || (rig.is_string() && r.rig_id == rig && r.compatible);
  if (!known) return field_error("rig_id", "a compatible rig on the bus (bench-1)", rig);
  if (body.value("loop", json()) == "cascade") return cascade_error(body);
  const json delays = body.value("delays_samples", json());
  if (!delays.is_array() || delays.empty()) return field_error("delays_samples", "a non-empty list of samples", delays);
  for (std::size_t i = 0; i < delays.size(); ++i) {
    if (!delays[i].is_number_integer() || delays[i] < 0 || delays[i] > 200) {
      return field_error("delays_samples[" + std::to_string(i) + "]", "an integer in [0, 200] samples", delays[i]);
    }
  }
  const json margins = body.value("phase_margins_deg", json());
  if (!margins.is_array() || margins.empty()) return field_error("phase_margins_deg", "a non-empty list of deg", margins);
  for (std::size_t i = 0; i < margins.size(); ++i) {
    if (!margins[i].is_number() || margins[i] <= 0 || margins[i] >= 90) {
      return field_error("phase_margins_deg[" + std::to_string(i) + "]", "a number in (0, 90) deg", margins[i]);
    }
  }
  const json amplitude = body.value("relay_amplitude", json());
  if (!amplitude.is_number() || amplitude <= 0 || amplitude > 50) {
    return field_error("relay_amplitude", "a number in (0, 50] (V for the current loop)", amplitude);
  }
  return "";
}

}  // namespace

int main(int argc, char** argv) {
  using relayrig::web::http_reply;
  using relayrig::web::http_request;
  relayrig::web::server_options options;
  options.port = 0;
  options.static_dir = relayrig::web::default_static_dir();
  int seconds = 600;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--port") options.port = static_cast<unsigned short>(std::atoi(argv[i + 1]));
    else if (flag == "--static") options.static_dir = argv[i + 1];
    else if (flag == "--seconds") seconds = std::atoi(argv[i + 1]);
    else {
      std::cerr << "usage: dashboard_fixture_server [--port N] [--static DIR] [--seconds S]\n";
      return 2;
    }
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  namespace frames = relayrig::dashboard::frames;
  const std::string version = "0.1.0-fixture";
  std::mutex mutex;
  fixture_data data;
  fill_fixture(data);
  fill_acceptance(data);
  relayrig::web::server server(options);
  std::vector<json> pending_events;

  server.route("GET", "/api/health", [&](const http_request&) {
    return http_reply{200, frames::health(version, 1).dump()};
  });
  server.route("GET", "/api/rigs", [&](const http_request&) {
    std::lock_guard lock(mutex);
    return http_reply{200, frames::rigs_reply(data.rigs).dump()};
  });
  server.route("GET", "/api/runs", [&](const http_request&) {
    return http_reply{200, frames::runs_reply(data.store.list_runs()).dump()};
  });
  // The run, its designs and their firmware form, as the back end answers them.
  server.route("GET", "/api/runs/", [&](const http_request& r) { return relayrig::dashboard::run_route(data.store, r); });
  server.route("GET", "/api/history", [&](const http_request& r) { return relayrig::dashboard::history_route(data.store, r); });
  server.route("GET", "/api/history/", [&](const http_request& r) { return relayrig::dashboard::history_route(data.store, r); });
  // The stop button's answer, as the back end's when the campaign ended within its wait.
  server.route("POST", "/api/campaigns/", [&](const http_request& r) {
    const std::string rest = r.path.substr(std::string("/api/campaigns/").size());
    const std::string id = rest.substr(0, rest.find('/'));
    if (rest != id + "/stop") return http_reply{404, relayrig::web::json_error("path: expected POST /api/campaigns/<campaign_id>/stop")};
    if (id != "c-3") return http_reply{404, relayrig::web::json_error("campaign " + id + ": not running on this dashboard")};
    return http_reply{200, frames::stop_reply({"c-3", "bench-1", "stopped from the dashboard", true}).dump()};
  });
  server.route("POST", "/api/campaigns", [&](const http_request& r) {
    const json body = json::parse(r.body, nullptr, false);
    if (body.is_discarded()) return http_reply{400, relayrig::web::json_error("body: expected JSON, got invalid text")};
    std::lock_guard lock(mutex);
    const std::string error = campaign_error(body, data.rigs);
    if (!error.empty()) return http_reply{400, relayrig::web::json_error(error)};
    const std::string id = "c-" + std::to_string(data.next_campaign++);
    const std::string rig = body["rig_id"];
    pending_events.push_back(
        frames::event(tuning_event(id, -1, "campaign_started", {{"request", body}, {"run_id", 0}, {"plant", "first_order"}}),
                      std::nullopt));
    return http_reply{202, frames::campaign_accepted(id, rig).dump()};
  });
  // The emergency stop, as the back end answers it when the controller acknowledged it.
  server.route("POST", "/api/rigs/", [&](const http_request& r) {
    const std::string rest = r.path.substr(std::string("/api/rigs/").size());
    const std::string rig = rest.substr(0, rest.find('/'));
    if (rest != rig + "/disarm") return http_reply{404, relayrig::web::json_error("path: expected POST /api/rigs/<rig_id>/disarm")};
    return http_reply{200, frames::disarm_reply({rig, 1, true, 4242, "", true}).dump()};
  }, relayrig::web::role::viewer);
  server.on_ws_connect([&] { return frames::hello(version).dump(); });

  try {
    server.start();
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return 1;
  }
  std::cout << "listening http://127.0.0.1:" << server.port() << "/" << std::endl;

  relay_scope scope;
  frames::broadcast_stamper stamper;  // seq and t_wall_us, as the back end stamps its frames
  auto broadcast = [&](json frame) {
    stamper.broadcast(std::move(frame), [&](std::string text) { server.broadcast(std::move(text)); });
  };
  // The running run 3's campaign goes on: an event every 0.5 s, an experiment started every 2 s.
  const char* kinds[] = {"experiment_started", "point_identified", "gains_designed", "validation_result"};
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
  for (int tick = 0; !stop_requested.load() && std::chrono::steady_clock::now() < deadline; ++tick) {
    for (int block = 0; block < 5; ++block)  // 20 ms of the relay test per 100 ms tick
      broadcast(frames::scope("bench-1", scope.next_block(50), "current_q"));
    relayrig::plant_status_t status{};
    status.preset = "first_order";
    status.step = static_cast<std::int64_t>(scope.step());
    status.time_s = scope.step() * 80e-6;
    status.lockstep_timeouts = tick / 50;
    status.retransmits = tick / 20;
    broadcast(frames::status("bench-1", status));
    if (tick % 10 == 0) {
      std::lock_guard lock(mutex);
      broadcast(frames::rigs(data.rigs));
    }
    if (tick % 5 == 2) {
      const int n = tick / 5;
      broadcast(frames::event(tuning_event("c-3", (n / 4) % 4, kinds[n % 4], {{"omega_rad_s", 4909.0}}), 3));
    }
    {
      std::lock_guard lock(mutex);
      for (auto& e : pending_events) broadcast(std::move(e));
      pending_events.clear();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  server.stop();
  return 0;
}
