// Recordings a CI job keeps (issue 10, item 4): `rig show RUN --csv|--json` and
// `rig export-gains RUN --format c-header|json` over a store that a real cascade
// wrote (`rig tune --spawn-local --store F`: plantsim and rig ctrl as processes
// on the bus), run as a user runs them. What could be wrong is checked against
// what could not have been copied from it: the store's JSON, the cascade's own
// choice made live by its rule, and a C compiler reading the header back.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "store/run_store.hpp"
#include "support/child_process.hpp"

namespace relayrig {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;

const std::string kRig = RELAYRIG_RIG;

std::string temp_path(const std::string& name) { return ::testing::TempDir() + name + "-" + std::to_string(getpid()); }

struct command_result {
  int exit_code = -1;
  std::string out;  // stdout, or stdout and stderr merged
};

// A command as a user types it; `merged` adds its stderr (the error line) to the output.
command_result run(const std::string& command, bool merged = false, std::chrono::milliseconds timeout = 30s) {
  testing::child_process p({"/bin/sh", "-c", command + (merged ? " 2>&1" : " 2>/dev/null")});
  command_result r;
  r.exit_code = p.wait(timeout);
  r.out = p.output();
  return r;
}

// RFC 4180 lines: fields split at commas outside quotes, "" inside quotes a quote.
std::vector<std::vector<std::string>> parse_csv(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> row;
  std::string field;
  bool quoted = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') field += '"', ++i;
      else if (c == '"') quoted = false;
      else field += c;
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      row.push_back(field), field.clear();
    } else if (c == '\n') {
      row.push_back(field), field.clear();
      rows.push_back(row), row.clear();
    } else {
      field += c;
    }
  }
  return rows;
}

// The rows of a CSV as maps column -> text.
std::vector<std::map<std::string, std::string>> csv_records(const std::string& text) {
  const auto rows = parse_csv(text);
  std::vector<std::map<std::string, std::string>> out;
  if (rows.empty()) return out;
  for (std::size_t r = 1; r < rows.size(); ++r) {
    EXPECT_EQ(rows[r].size(), rows[0].size()) << "row " << r;
    std::map<std::string, std::string> m;
    for (std::size_t c = 0; c < rows[0].size() && c < rows[r].size(); ++c) m[rows[0][c]] = rows[r][c];
    out.push_back(m);
  }
  return out;
}

double number(const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  EXPECT_TRUE(!text.empty() && *end == '\0') << "not a number: '" << text << "'";
  return v;
}

const json& stage_of(const json& out, const std::string& loop) {
  for (const auto& s : out.at("stages"))
    if (s.at("loop") == loop) return s;
  throw std::runtime_error("no stage " + loop);
}

// The fastest_within_overshoot rule of docs/cascade.md, read off the dashboard's
// JSON: the shortest measured rise time among the designs whose measured
// overshoot is within the bound; of equal ones, the larger margin.
std::pair<int, double> fastest_within(const json& shown, double max_overshoot_pct) {
  std::pair<int, double> best{-1, 0.0};
  double best_rise = 0.0;
  for (const auto& p : shown.at("points"))
    for (const auto& d : p.value("designs", json::array())) {
      const json v = d.value("validation", json());
      if (!v.is_object() || !v["overshoot_pct"].is_number() || !v["rise_time_s"].is_number()) continue;
      if (v["overshoot_pct"].get<double>() > max_overshoot_pct) continue;
      const double rise = v["rise_time_s"].get<double>(), pm = d["phase_margin_deg"].get<double>();
      if (best.first < 0 || rise < best_rise || (rise == best_rise && pm > best.second))
        best = {p["index"].get<int>(), pm}, best_rise = rise;
    }
  return best;
}

const json& design_of(const json& shown, int point, double pm) {
  for (const auto& p : shown.at("points"))
    if (p["index"] == point)
      for (const auto& d : p.at("designs"))
        if (d["phase_margin_deg"].get<double>() == pm) return d;
  throw std::runtime_error("no design " + std::to_string(point) + "/" + std::to_string(pm));
}

const json& point_of(const json& shown, int point) {
  for (const auto& p : shown.at("points"))
    if (p["index"] == point) return p;
  throw std::runtime_error("no point " + std::to_string(point));
}

// The header's values as a C program reads them: compiled with the system's cc
// (C99, every warning an error), run, its output parsed. %.17g prints a double
// that reads back to itself.
std::map<std::string, std::string> header_values(const std::string& header_path, const std::string& prefix) {
  const std::string program = temp_path("read-gains") + ".c", binary = temp_path("read-gains");
  std::ofstream(program) << "#include <stdio.h>\n#include \"" << header_path << "\"\n"
                         << "int main(void) {\n"
                         << "  const double kp = " << prefix << "KP, ki = " << prefix << "KI;\n"
                         << "  const char *loop = " << prefix << "LOOP;\n"
                         << "  printf(\"kp %.17g\\n\", kp);\n"
                         << "  printf(\"ki %.17g\\n\", ki);\n"
                         << "  printf(\"ts %.17g\\n\", " << prefix << "TS_S);\n"
                         << "  printf(\"c0 %.17g\\n\", " << prefix << "TUSTIN_C0);\n"
                         << "  printf(\"c1 %.17g\\n\", " << prefix << "TUSTIN_C1);\n"
                         << "  printf(\"output_limit %.17g\\n\", " << prefix << "OUTPUT_LIMIT);\n"
                         << "  printf(\"current_limit_a %.17g\\n\", " << prefix << "CURRENT_LIMIT_A);\n"
                         << "  printf(\"voltage_limit_v %.17g\\n\", " << prefix << "VOLTAGE_LIMIT_V);\n"
                         << "  printf(\"phase_margin_deg %.17g\\n\", " << prefix << "PHASE_MARGIN_DEG);\n"
                         << "  printf(\"delay_samples %d\\n\", " << prefix << "DELAY_SAMPLES);\n"
                         << "  printf(\"run_id %d\\n\", " << prefix << "RUN_ID);\n"
                         << "  printf(\"loop %s\\n\", loop);\n"
                         << "  printf(\"campaign_id %s\\n\", " << prefix << "CAMPAIGN_ID);\n"
                         << "  printf(\"plant %s\\n\", " << prefix << "PLANT);\n"
                         << "  return 0;\n}\n";
  const command_result cc =
      run("cc -std=c99 -pedantic -Wall -Wextra -Werror -o " + binary + " " + program, /*merged=*/true);
  EXPECT_EQ(cc.exit_code, 0) << cc.out;
  std::map<std::string, std::string> values;
  if (cc.exit_code != 0) return values;
  std::istringstream lines(run(binary).out);
  std::string key, value;
  while (lines >> key >> value) values[key] = value;
  return values;
}

// One cascade (current_d, current_q, then speed with the chosen current_q
// gains), stored; each stage is a run of the store.
TEST(ShowExportOverBus, AStoredCascadeShowsAndExportsTheStoresValuesAndTheCascadesOwnChoiceInFirmwareForm) {
  const std::string store = temp_path("show-export") + ".sqlite";
  std::remove(store.c_str());
  const std::string request = temp_path("show-export-request") + ".json";
  // The speed stage chooses by bandwidth on its identified model, the current
  // stages by the fastest measured step: export-gains must choose as the live
  // cascade did, from what the store kept.
  std::ofstream(request) << R"({"loop": "cascade", "preset": "ema-pmsm-10pp",
    "current": {"delays_samples": [1, 3], "phase_margins_deg": [60, 45], "relay_amplitude": 10},
    "speed": {"delays_samples": [3, 4], "phase_margins_deg": [60, 45], "relay_amplitude": 2, "speed_rad_s": 50,
              "record_samples": 700, "validation_samples": 250,
              "select": {"rule": "target_bandwidth", "bandwidth_hz": 8}},
    "select": {"rule": "fastest_within_overshoot", "max_overshoot_pct": 25}})";
  const command_result tune = run(kRig + " tune --request " + request + " --spawn-local --store " + store +
                                      " --lcm-url '" + testing::test_lcm_url() + "'",
                                  false, 200s);
  const json out = json::parse(tune.out, nullptr, false);
  ASSERT_FALSE(out.is_discarded()) << "rig tune printed no JSON";
  ASSERT_EQ(tune.exit_code, 0) << out.value("error", "");
  ASSERT_EQ(out["status"], "finished") << out["error"];

  const json& d_stage = stage_of(out, "current_d");
  const json& speed_stage = stage_of(out, "speed");
  const std::string d_run = std::to_string(d_stage["run_id"].get<long long>());
  const std::string speed_run = std::to_string(speed_stage["run_id"].get<long long>());
  const std::string at = " --store " + store;

  // ---- rig show --json: the run as the dashboard serves it, points and designs as the campaign made them.
  const command_result shown_d = run(kRig + " show " + d_run + at + " --json");
  ASSERT_EQ(shown_d.exit_code, 0);
  const json sd = json::parse(shown_d.out, nullptr, false);
  ASSERT_FALSE(sd.is_discarded()) << shown_d.out.substr(0, 400);
  EXPECT_EQ(sd["run"]["loop"], "current_d");
  EXPECT_EQ(sd["run"]["campaign_id"], d_stage["campaign_id"]);
  EXPECT_EQ(sd["units"]["kp"], "V/A");
  EXPECT_TRUE(sd["bode"].is_object()) << "the dashboard's Bode plot of the run";
  EXPECT_TRUE(sd["truth_nyquist"].is_array()) << "the dashboard's true Nyquist curve";
  ASSERT_EQ(sd["points"].size(), d_stage["points"].size());
  int d_designs = 0;
  for (std::size_t i = 0; i < sd["points"].size(); ++i) {
    const json &shown = sd["points"][i], &live = d_stage["points"][i];
    EXPECT_EQ(shown["fourier"], live["fourier"]) << i;
    EXPECT_EQ(shown["truth"], live["truth"]) << i;
    ASSERT_EQ(shown["designs"].size(), live["designs"].size()) << i;
    for (std::size_t k = 0; k < shown["designs"].size(); ++k) {
      EXPECT_EQ(shown["designs"][k]["kp"], live["designs"][k]["kp"]);
      EXPECT_EQ(shown["designs"][k]["validation"], live["designs"][k]["validation"]);
      ++d_designs;
    }
  }
  ASSERT_EQ(d_designs, 4);

  // ---- rig show --csv: a row per design, SI units in the names, the store's numbers to the last bit.
  const command_result csv_d = run(kRig + " show " + d_run + at + " --csv");
  ASSERT_EQ(csv_d.exit_code, 0);
  const auto rows = csv_records(csv_d.out);
  ASSERT_EQ(rows.size(), 4u) << csv_d.out;
  for (const auto& r : rows) {
    ASSERT_TRUE(r.count("kp_v_per_a") && r.count("ki_v_per_a_s") && r.count("fourier_magnitude_a_per_v")) << csv_d.out;
    EXPECT_EQ(r.at("loop"), "current_d");
    EXPECT_EQ(r.at("run_id"), d_run);
    const int point = static_cast<int>(number(r.at("point_index")));
    const double pm = number(r.at("phase_margin_deg"));
    const json& d = design_of(sd, point, pm);
    const json& p = point_of(sd, point);
    EXPECT_EQ(number(r.at("kp_v_per_a")), d["kp"].get<double>());
    EXPECT_EQ(number(r.at("ki_v_per_a_s")), d["ki"].get<double>());
    EXPECT_EQ(number(r.at("achieved_phase_margin_deg")), d["achieved_phase_margin_deg"].get<double>());
    EXPECT_EQ(number(r.at("measured_overshoot_pct")), d["validation"]["overshoot_pct"].get<double>());
    EXPECT_EQ(number(r.at("predicted_overshoot_pct")), d["predicted"]["overshoot_pct"].get<double>());
    EXPECT_EQ(number(r.at("omega_rad_s")), p["omega_rad_s"].get<double>());
    EXPECT_EQ(number(r.at("truth_phase_rad")), p["truth"]["phase"].get<double>());
    // tau = M T_s, and the current loop's T_s is the firmware's 80 us.
    EXPECT_EQ(number(r.at("delay_s")), p["delay_samples"].get<double>() * p["sample_time_s"].get<double>());
    EXPECT_NEAR(number(r.at("sample_time_s")), 80e-6, 1e-12);
  }
  // The speed loop's units: K_p in A s/rad, K_i in A/rad, the step in rad/s.
  const command_result csv_speed = run(kRig + " show " + speed_run + at + " --csv");
  ASSERT_EQ(csv_speed.exit_code, 0);
  const auto speed_rows = csv_records(csv_speed.out);
  ASSERT_EQ(speed_rows.size(), 4u) << csv_speed.out;
  for (const char* column : {"kp_a_s_per_rad", "ki_a_per_rad", "step_amplitude_rad_per_s", "fourier_magnitude_rad_per_s_per_a"})
    EXPECT_TRUE(speed_rows[0].count(column)) << column << " in " << csv_speed.out.substr(0, csv_speed.out.find('\n'));

  // ---- export-gains by the fastest_within_overshoot rule: what the cascade chose live, and what the rule says of the JSON.
  const command_result by_rule = run(kRig + " export-gains " + d_run + at +
                                     " --format json --rule fastest_within_overshoot --max-overshoot 25");
  ASSERT_EQ(by_rule.exit_code, 0) << by_rule.out;
  const json e = json::parse(by_rule.out, nullptr, false);
  ASSERT_FALSE(e.is_discarded()) << by_rule.out;
  const json& live_d = out["chosen"]["current_d"];
  EXPECT_EQ(e["kp"]["value"], live_d["kp"]);
  EXPECT_EQ(e["ki"]["value"], live_d["ki"]);
  EXPECT_EQ(e["point"]["index"], live_d["point_index"]);
  EXPECT_EQ(e["kp"]["unit"], "V/A");
  EXPECT_EQ(e["ki"]["unit"], "V/(A·s)");
  const auto [fast_point, fast_pm] = fastest_within(sd, 25.0);
  ASSERT_GE(fast_point, 0) << "no design within 25 % overshoot";
  EXPECT_EQ(e["point"]["index"].get<int>(), fast_point);
  EXPECT_EQ(e["phase_margin_deg"]["requested"].get<double>(), fast_pm);
  EXPECT_EQ(e["kp"]["value"], design_of(sd, fast_point, fast_pm)["kp"]);
  EXPECT_EQ(e["sample_time_s"], point_of(sd, fast_point)["sample_time_s"]);
  EXPECT_EQ(e["limits"]["voltage_limit_v"], sd["request"]["voltage_limit_v"]);
  EXPECT_EQ(e["limits"]["output_limit"], sd["request"]["voltage_limit_v"]);  // the current PIs' output is the voltage

  // ---- by target_bandwidth on the speed run: the same choice as the live cascade, whose
  // model was fitted in the campaign; export-gains refits it from the stored points.
  const command_result by_bw =
      run(kRig + " export-gains " + speed_run + at + " --format json --rule target_bandwidth --bandwidth-hz 8");
  ASSERT_EQ(by_bw.exit_code, 0) << by_bw.out;
  const json eb = json::parse(by_bw.out, nullptr, false);
  const json& live_speed = out["chosen"]["speed"];
  EXPECT_EQ(eb["kp"]["value"], live_speed["kp"]);
  EXPECT_EQ(eb["ki"]["value"], live_speed["ki"]);
  EXPECT_EQ(eb["model_bandwidth_hz"], live_speed["model_bandwidth_hz"]);
  EXPECT_EQ(eb["kp"]["unit"], "A·s/rad");
  EXPECT_EQ(eb["inner"]["kp"], out["chosen"]["current_q"]["kp"]);
  EXPECT_EQ(eb["limits"]["output_limit"], eb["limits"]["current_limit_a"]);  // the speed PI's output is i_q*

  // ---- the C header, by hand (point and margin): cc reads back the stored doubles.
  const json& any_point = sd["points"].back();
  const int point = any_point["index"].get<int>();
  const double pm = any_point["designs"].back()["phase_margin_deg"].get<double>();
  const std::string header = temp_path("gains") + ".h";
  const command_result hdr = run(kRig + " export-gains " + d_run + at + " --format c-header --point " +
                                 std::to_string(point) + " --phase-margin " + json(pm).dump() + " > " + header);
  ASSERT_EQ(hdr.exit_code, 0);
  const auto v = header_values(header, "RELAYRIG_CURRENT_D_");
  ASSERT_FALSE(v.empty());
  const json& chosen = design_of(sd, point, pm);
  const double ts = any_point["sample_time_s"].get<double>();
  EXPECT_EQ(number(v.at("kp")), chosen["kp"].get<double>());
  EXPECT_EQ(number(v.at("ki")), chosen["ki"].get<double>());
  EXPECT_EQ(number(v.at("ts")), ts);
  // Tustin as the firmware applies it (control/pi_controller.hpp): c0 = K_p + K_i T_s/2, c1 = -K_p + K_i T_s/2;
  // a relative 1e-15 is a couple of roundings of one product and one sum.
  EXPECT_NEAR(number(v.at("c0")), chosen["kp"].get<double>() + 0.5 * chosen["ki"].get<double>() * ts,
              1e-15 * std::abs(chosen["kp"].get<double>()));
  EXPECT_NEAR(number(v.at("c1")), -chosen["kp"].get<double>() + 0.5 * chosen["ki"].get<double>() * ts,
              1e-15 * std::abs(chosen["kp"].get<double>()));
  EXPECT_EQ(number(v.at("current_limit_a")), sd["request"]["current_limit_a"].get<double>());
  EXPECT_EQ(number(v.at("voltage_limit_v")), sd["request"]["voltage_limit_v"].get<double>());
  EXPECT_EQ(number(v.at("output_limit")), sd["request"]["voltage_limit_v"].get<double>());
  EXPECT_EQ(number(v.at("phase_margin_deg")), pm);
  EXPECT_EQ(number(v.at("delay_samples")), any_point["delay_samples"].get<double>());
  EXPECT_EQ(v.at("run_id"), d_run);
  EXPECT_EQ(v.at("loop"), "current_d");
  EXPECT_EQ(v.at("campaign_id"), sd["run"]["campaign_id"].get<std::string>());
  EXPECT_EQ(v.at("plant"), "ema-pmsm-10pp");

  // The speed loop's header compiles too, its names after its loop.
  const std::string speed_header = temp_path("speed-gains") + ".h";
  ASSERT_EQ(run(kRig + " export-gains " + speed_run + at + " --format c-header --rule target_bandwidth --bandwidth-hz 8 > " +
                speed_header)
                .exit_code,
            0);
  const auto sv = header_values(speed_header, "RELAYRIG_SPEED_");
  ASSERT_FALSE(sv.empty());
  EXPECT_EQ(number(sv.at("kp")), live_speed["kp"].get<double>());
  EXPECT_EQ(number(sv.at("output_limit")), number(sv.at("current_limit_a")));

  // ---- bad input on this run: exit 2, the flag named; no choice made for the user.
  struct bad_case {
    std::string args;
    std::string says;
  };
  const bad_case bad[] = {
      {"show 999" + at + " --json", "error: RUN: no run 999 in " + store},
      {"export-gains 999" + at + " --format json --point 0", "error: RUN: no run 999 in " + store},
      // Four designs and no choice: every option listed.
      {"export-gains " + d_run + at + " --format c-header", "error: --point/--rule: expected one design"},
      {"export-gains " + d_run + at + " --format c-header", "--point " + std::to_string(point) + " --phase-margin " +
                                                                json(pm).dump() + " (delay "},
      {"export-gains " + d_run + at + " --format json --point " + std::to_string(point),
       "error: --point: expected one design, chosen by"},
      {"export-gains " + d_run + at + " --format json --point 0 --phase-margin 33", "has no design for --point 0 --phase-margin 33"},
      {"export-gains " + d_run + at + " --format json --rule target_bandwidth", "error: --bandwidth-hz: the target_bandwidth rule needs"},
      {"export-gains " + d_run + at + " --format json --rule fastest_within_overshoot --max-overshoot 150",
       "error: --max-overshoot: expected a percentage in [0, 100], got 150"},
      {"export-gains " + d_run + at + " --format json --rule fastest_within_overshoot --point 0", "error: --point:"},
      {"export-gains " + d_run + at + " --format json --rule fastest_within_overshoot --bandwidth-hz 5", "error: --bandwidth-hz:"},
      {"export-gains " + d_run + at + " --format json --max-overshoot 5", "error: --max-overshoot: belongs to --rule"},
      {"export-gains " + d_run + at + " --format yaml --point 0", "--format"},
      {"export-gains " + d_run + at + " --format json --rule slowest", "--rule"},
  };
  for (const auto& c : bad) {
    const command_result r = run(kRig + " " + c.args, /*merged=*/true);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.says), std::string::npos) << c.args << "\n" << r.out;
  }
  // A rule that leaves nothing is a question without an answer (exit 3), not bad input.
  const command_result none = run(kRig + " export-gains " + d_run + at +
                                      " --format json --rule fastest_within_overshoot --max-overshoot 0",
                                  true);
  if (fastest_within(sd, 0.0).first < 0) {
    EXPECT_EQ(none.exit_code, 3) << none.out;
    EXPECT_NE(none.out.find("error: --rule: run " + d_run + ": none of the 4 measured designs kept its overshoot within"),
              std::string::npos)
        << none.out;
  }
  std::remove(store.c_str());
}

// Bad input that needs no run: exit 2 with the flag named, and no store created by a command that only reads.
TEST(ShowExportOverBus, BadRunIdsFormatsAndStoresExitTwoNamingTheFieldWithoutCreatingAStore) {
  const std::string store = temp_path("show-export-empty") + ".sqlite";
  std::remove(store.c_str());
  { const store::run_store empty(store); }  // a real, empty store
  const std::string missing = temp_path("no-such-store") + ".sqlite";
  std::remove(missing.c_str());
  struct bad_case {
    std::string args;
    std::string says;
  };
  const bad_case bad[] = {
      {"show 1 --store " + store + " --json", "error: RUN: no run 1 in " + store},
      {"show abc --store " + store + " --json", "error: RUN: expected a run id (a positive integer"},
      {"show 0 --store " + store + " --csv", "error: RUN: expected a run id"},
      {"show 1 --store " + store + " --csv --json", "error: --csv/--json: one format"},
      {"show 1 --store " + store, "error: --csv/--json: a format"},
      {"show 1 --store " + missing + " --json", "error: --store: expected a run store"},
      {"export-gains 1 --store " + missing + " --format json", "error: --store: expected a run store"},
      {"export-gains 1 --store " + store + " --format json", "error: RUN: no run 1 in " + store},
      {"export-gains 1 --store " + store, "--format"},
  };
  for (const auto& c : bad) {
    const command_result r = run(kRig + " " + c.args, /*merged=*/true);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.says), std::string::npos) << c.args << "\n" << r.out;
  }
  std::ifstream created(missing);
  EXPECT_FALSE(created.good()) << "a read-only command created " << missing;
  std::remove(store.c_str());
}

}  // namespace
}  // namespace relayrig
