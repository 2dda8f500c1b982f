#include "dashboard/gains_export.hpp"

#include <cctype>
#include <numbers>

#include <fmt/core.h>

#include "control/pi_controller.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;

std::string fmt_number(double x) { return fmt::format("{:.4g}", x); }

// Text fit for a C comment (no "*/", ASCII for any firmware tool chain).
std::string c_comment(std::string s) {
  for (std::size_t at; (at = s.find("*/")) != std::string::npos;) s.replace(at, 2, "* /");
  for (std::size_t at; (at = s.find("\xC2\xB7")) != std::string::npos;) s.replace(at, 2, "*");
  return s;
}

std::string c_string(const std::string& s) {
  std::string q = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') q += '\\';
    q += c;
  }
  return q + "\"";
}

// A double literal that reads back to the same double (nlohmann writes the
// shortest such digits); always with a '.' or an exponent, so C reads a double.
std::string c_double(const json& v) {
  std::string s = v.dump();
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

}  // namespace

// Everything the firmware form says, in one JSON document (the C header is written from it).
json gains_json(const gains_choice& c, const json& details, const loop_units& u) {
  const json& run = details.at("run");
  const json request = details.value("request", json()).is_object() ? details.at("request") : json::object();
  const json& p = c.design.point;
  const json& row = c.design.row;
  const std::string loop = run.value("loop", "");
  const bool speed = loop == "speed";
  const double ts = p.at("sample_time_s").get<double>();
  const auto tustin = control::tustin_pi::of(c.design.summary.gains, ts);
  const double current_limit = request.value("current_limit_a", 0.0), voltage_limit = request.value("voltage_limit_v", 0.0);
  json j{{"loop", loop},
         {"run_id", run.at("id")},
         {"campaign_id", run.at("campaign_id")},
         {"rig_id", run.at("rig_id")},
         {"plant", run.at("plant")},
         {"pi",
          {{"form", "parallel"},
           {"law", "u = kp e + ki integral(e) dt, e = reference - measurement (seed 1 eq. 2)"},
           {"discretisation", "tustin"},
           {"firmware", "u[n] = kp e[n] + I[n], I[n] = I[n-1] + ki T_s (e[n] + e[n-1])/2 (control/pi_controller.hpp)"},
           {"anti_windup", "conditional integration: I moves only as far as puts u at its limit, and stays within it"},
           {"u", u.u},
           {"y", u.y}}},
         {"kp", {{"value", c.design.summary.gains.kp}, {"unit", u.kp}}},
         {"ki", {{"value", c.design.summary.gains.ki}, {"unit", u.ki}}},
         {"ti_s", row.value("ti", json(nullptr))},
         {"sample_time_s", ts},
         {"tustin", {{"c0", tustin.c0}, {"c1", tustin.c1}, {"of", "C(z) = (c0 z + c1)/(z - 1), unit of kp"}}},
         {"limits",
          {{"current_limit_a", current_limit},
           {"voltage_limit_v", voltage_limit},
           {"output_limit", speed ? current_limit : voltage_limit},
           {"output_limit_of", speed ? "current_limit_a: the q-axis current reference"
                                     : "voltage_limit_v: each axis's voltage, and the vector within V_dc/sqrt(3)"}}},
         {"point",
          {{"index", p.value("index", 0)},
           {"delay_samples", p.value("delay_samples", 0)},
           {"delay_s", p.value("delay_samples", 0) * ts},
           {"omega_rad_s", p.value("omega_rad_s", json(nullptr))},
           {"period_samples", p.value("period_samples", json(nullptr))},
           {"estimator", request.value("estimator", "fourier")}}},
         {"phase_margin_deg",
          {{"requested", c.design.summary.phase_margin_deg},
           {"achieved", row.value("achieved_phase_margin_deg", json(nullptr))},
           {"achieved_of", "the firmware's Tustin PI on the plant's true sampled loop (ground truth)"}}},
         {"chosen_by", c.chosen_by},
         {"reason", c.reason}};
  if (const auto& v = row.value("validation", json()); v.is_object())
    j["measured"] = {{"overshoot_pct", v.value("overshoot_pct", json(nullptr))},
                     {"rise_time_s", v.value("rise_time_s", json(nullptr))},
                     {"settling_time_s", v.value("settling_time_s", json(nullptr))}};
  if (c.design.summary.model_bandwidth_rad_s)
    j["model_bandwidth_hz"] = *c.design.summary.model_bandwidth_rad_s / (2.0 * std::numbers::pi);
  if (speed)
    j["inner"] = {{"kp", request.value("inner_kp", json(nullptr))},
                  {"ki", request.value("inner_ki", json(nullptr))},
                  {"unit_kp", "V/A"},
                  {"unit_ki", "V/(A·s)"},
                  {"of", "the current loop's gains closed while the speed loop was tuned"},
                  {"speed_rad_s", request.value("speed_rad_s", json(nullptr))},
                  {"load_connected", request.value("load_connected", false)}};
  return j;
}

std::string gains_c_header(const json& e) {
  const std::string loop = e.at("loop");
  std::string up;
  for (const char c : loop) up += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  const std::string pre = "RELAYRIG_" + up + "_";
  const json& pt = e.at("point");
  const json& pm = e.at("phase_margin_deg");
  auto number_or_dash = [](const json& v) { return v.is_number() ? fmt_number(v.get<double>()) : std::string("-"); };
  std::string h;
  h += fmt::format("/* RelayRig gains of the {} loop: run {}, campaign {}, rig {}, plant {}.\n", loop,
                   e.at("run_id").get<std::int64_t>(), c_comment(e.at("campaign_id")), c_comment(e.at("rig_id")),
                   c_comment(e.at("plant")));
  h += " * Written by rig export-gains; the values read back to the stored doubles.\n *\n";
  h += " * PI, parallel form (seed 1 eq. 2): u = KP e + KI * integral of e dt, e = reference - measurement,\n";
  h += fmt::format(" * u in {}, e in {}. Tustin, as the RelayRig firmware runs it (control/pi_controller.hpp):\n",
                   c_comment(e["pi"]["u"]), c_comment(e["pi"]["y"]));
  h += " *   u[n] = KP e[n] + I[n],  I[n] = I[n-1] + KI TS_S (e[n] + e[n-1]) / 2,\n";
  h += " *   |u| <= OUTPUT_LIMIT, anti-windup by conditional integration (I moves only as far as puts u\n";
  h += " *   at the limit, and stays within it); unsaturated: C(z) = (TUSTIN_C0 z + TUSTIN_C1) / (z - 1).\n *\n";
  h += fmt::format(" * Identified point {}: inserted delay {} samples ({} s), omega {} rad/s, {} estimate.\n",
                   pt.at("index").get<int>(), pt.at("delay_samples").get<int>(), number_or_dash(pt.at("delay_s")),
                   number_or_dash(pt.at("omega_rad_s")), c_comment(pt.at("estimator")));
  h += fmt::format(" * Phase margin: requested {} deg, achieved {} deg (on the plant's true sampled loop).\n",
                   number_or_dash(pm.at("requested")), number_or_dash(pm.at("achieved")));
  h += " * Chosen: " + c_comment(e.at("reason")) + ".\n */\n";
  h += "#ifndef " + pre + "GAINS_H\n#define " + pre + "GAINS_H\n\n";
  auto define = [&](const std::string& name, const std::string& value, const std::string& comment) {
    h += fmt::format("#define {}{} {} /* {} */\n", pre, name, value, c_comment(comment));
  };
  define("KP", c_double(e["kp"]["value"]), "[" + e["kp"]["unit"].get<std::string>() + "] proportional gain K_p");
  define("KI", c_double(e["ki"]["value"]), "[" + e["ki"]["unit"].get<std::string>() + "] integral gain K_i");
  define("TS_S", c_double(e.at("sample_time_s")), "[s] sample time T_s of the loop");
  define("TUSTIN_C0", c_double(e["tustin"]["c0"]), "[" + e["kp"]["unit"].get<std::string>() + "] K_p + K_i T_s / 2");
  define("TUSTIN_C1", c_double(e["tustin"]["c1"]), "[" + e["kp"]["unit"].get<std::string>() + "] -K_p + K_i T_s / 2");
  define("OUTPUT_LIMIT", c_double(e["limits"]["output_limit"]),
         "[" + e["pi"]["u"].get<std::string>() + "] |u| limit: " + e["limits"]["output_limit_of"].get<std::string>());
  define("CURRENT_LIMIT_A", c_double(e["limits"]["current_limit_a"]), "[A] current limit of the tuning request");
  define("VOLTAGE_LIMIT_V", c_double(e["limits"]["voltage_limit_v"]), "[V] voltage limit of the tuning request");
  if (e.contains("inner")) {
    const json& in = e["inner"];
    if (in["kp"].is_number()) define("INNER_KP", c_double(in["kp"]), "[V/A] the current loop's K_p it was tuned with");
    if (in["ki"].is_number()) define("INNER_KI", c_double(in["ki"]), "[V/(A*s)] the current loop's K_i it was tuned with");
  }
  define("PHASE_MARGIN_DEG", c_double(pm.at("requested")), "[deg] requested phase margin");
  if (pm.at("achieved").is_number())
    define("ACHIEVED_PHASE_MARGIN_DEG", c_double(pm.at("achieved")), "[deg] achieved on the true sampled loop");
  define("DELAY_SAMPLES", std::to_string(pt.at("delay_samples").get<int>()), "inserted delay of the relay test [samples]");
  if (pt.at("omega_rad_s").is_number())
    define("OMEGA_RAD_S", c_double(pt.at("omega_rad_s")), "[rad/s] frequency of the identified point");
  define("RUN_ID", std::to_string(e.at("run_id").get<std::int64_t>()), "run in the store (rig runs)");
  define("CAMPAIGN_ID", c_string(e.at("campaign_id")), "campaign");
  define("PLANT", c_string(e.at("plant")), "plant the rig reported");
  define("LOOP", c_string(loop), "loop");
  h += "\n#endif /* " + pre + "GAINS_H */\n";
  return h;
}


}  // namespace relayrig::dashboard
