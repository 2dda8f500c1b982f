// Bad input gives a clear error or a fault, never a crash: invalid preset files,
// unknown preset names, NaN/Inf actuation (a fault, never integrated),
// out-of-order step indices, and malformed command lines (exit 2, "error: <flag>: ...").
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "bus/contract.hpp"
#include "plantsim/cli.hpp"
#include "plantsim/executive.hpp"
#include "plantsim/presets.hpp"
#include "plantsim_test_configs.hpp"

namespace relayrig::plantsim {
namespace {

std::string preset_error_of(const nlohmann::json& j) {
  try {
    (void)parse_preset(j, "bad.json");
  } catch (const preset_error& e) {
    return e.what();
  }
  return "";
}

void expect_rejected(const nlohmann::json& j, const std::string& field, const std::string& value_text) {
  const std::string msg = preset_error_of(j);
  ASSERT_FALSE(msg.empty()) << "accepted: " << j.dump();
  EXPECT_NE(msg.find(field), std::string::npos) << msg;
  if (!value_text.empty()) {
    EXPECT_NE(msg.find(value_text), std::string::npos) << msg;
  }
}

TEST(PresetValidation, MissingPhysicalParameterIsRejectedNamingTheField) {
  auto j = test::pmsm_json();
  j.erase("rs_ohm");
  expect_rejected(j, "rs_ohm", "missing");
}

TEST(PresetValidation, NegativeAndZeroParametersAreRejectedNamingFieldAndValue) {
  for (const char* f : {"rs_ohm", "ld_h", "lq_h", "flux_wb", "inertia_kgm2", "dc_link_v"}) {
    auto j = test::pmsm_json();
    j[f] = -0.25;
    expect_rejected(j, f, "-0.25");
    j[f] = 0;
    expect_rejected(j, f, "got 0");
  }
  auto j = test::pmsm_json();
  j["friction_nms"] = -1e-3;
  expect_rejected(j, "friction_nms", "-0.001");
  j = test::pmsm_json();
  j["pole_pairs"] = 0;
  expect_rejected(j, "pole_pairs", "0");
  j["pole_pairs"] = 2.5;
  expect_rejected(j, "pole_pairs", "2.5");
}

TEST(PresetValidation, NonFiniteNumbersAreRejected) {
  auto j = test::pmsm_json();
  j["rs_ohm"] = std::numeric_limits<double>::infinity();
  expect_rejected(j, "rs_ohm", "non-finite");
  j = test::pmsm_json();
  j["flux_wb"] = std::numeric_limits<double>::quiet_NaN();  // nlohmann stores NaN as a number
  expect_rejected(j, "flux_wb", "");
  // In a file, JSON has no NaN; 1e999 overflows and is refused by the parser.
  const auto f = std::filesystem::temp_directory_path() / "plantsim_overflow_preset.json";
  std::ofstream(f) << R"({"machine":"pmsm","rs_ohm":1e999})";
  EXPECT_THROW((void)load_preset_file(f.string()), preset_error);
}

TEST(PresetValidation, WrongTypesAndUnknownKeysAreRejected) {
  auto j = test::pmsm_json();
  j["ld_h"] = "2 mH";
  expect_rejected(j, "ld_h", "\"2 mH\"");
  j = test::pmsm_json();
  j["rs_ohms"] = 0.5;  // a typo would otherwise fall back silently
  expect_rejected(j, "rs_ohms", "unknown");
  j = test::pmsm_json();
  j["machine"] = "induction";
  expect_rejected(j, "machine", "induction");
  expect_rejected(nlohmann::json::array(), "JSON object", "");
}

TEST(PresetValidation, InconsistentLimitsAreRejected) {
  auto j = test::pmsm_json();
  j["over_voltage_v"] = 200;  // below the 270 V link
  expect_rejected(j, "over_voltage_v", "200");
  j = test::pmsm_json();
  j = test::with_capacitor_link(j, 1e-3, 300, 320, 10);
  expect_rejected(j, "brake_off_v", "320");
}

TEST(PresetValidation, EveryShippedPresetIsValid) {
  const auto names = preset_names();
  for (const char* n : {"ema-pmsm-10pp", "pmfsm-7pp", "dc-load", "seed1-first-order"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
  for (const auto& n : names) EXPECT_NO_THROW((void)load_preset(n)) << n;
  const plant_config ema = load_preset("ema-pmsm-10pp");
  EXPECT_EQ(ema.motor.pole_pairs, 10);
  EXPECT_EQ(ema.motor.ld_h, ema.motor.lq_h);  // surface PM
  EXPECT_EQ(load_preset("pmfsm-7pp").motor.pole_pairs, 7);
  const plant_config dc = load_preset("dc-load");
  EXPECT_TRUE(dc.load.present);
  EXPECT_GE(dc.protection.over_speed_rad_s, 500 * 2 * M_PI / 60);
}

TEST(PresetValidation, UnknownPresetNameListsTheKnownOnes) {
  try {
    (void)load_preset("ema-pmsm-12pp");
    FAIL();
  } catch (const preset_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("--preset"), std::string::npos);
    EXPECT_NE(m.find("ema-pmsm-10pp"), std::string::npos);
    EXPECT_NE(m.find("ema-pmsm-12pp"), std::string::npos);
  }
}

TEST(PresetValidation, PresetFileErrorsNameTheFlagFileAndField) {
  const auto dir = std::filesystem::temp_directory_path();
  const auto missing = dir / "plantsim_no_such_preset.json";
  EXPECT_THROW((void)load_preset_file(missing.string()), preset_error);
  const auto broken = dir / "plantsim_broken_preset.json";
  std::ofstream(broken) << "{ \"machine\": \"pmsm\", ";
  EXPECT_THROW((void)load_preset_file(broken.string()), preset_error);
  const auto negative = dir / "plantsim_negative_preset.json";
  auto j = test::pmsm_json();
  j["inertia_kgm2"] = -5e-4;
  std::ofstream(negative) << j.dump();
  try {
    (void)load_preset_file(negative.string());
    FAIL();
  } catch (const preset_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("--preset-file"), std::string::npos) << m;
    EXPECT_NE(m.find("inertia_kgm2"), std::string::npos) << m;
    EXPECT_NE(m.find("-0.0005"), std::string::npos) << m;
  }
}

phase_actuation_t voltage_answer(std::int64_t step, double va) {
  phase_actuation_t a{};
  a.answers_step = step;
  a.command_kind = 1;
  a.inverter_enable = 1;
  a.phase_voltage_v[0] = va;
  a.phase_voltage_v[1] = -va / 2;
  a.phase_voltage_v[2] = -va / 2;
  return a;
}

TEST(ActuationGate, NanActuationIsABadCommandFaultAndIsNeverIntegrated) {
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                     -std::numeric_limits<double>::infinity()}) {
    plant_executive ex(test::config(test::pmsm_json()), 1);
    phase_sensors_t s{};
    ex.fill(s);
    EXPECT_EQ(ex.accept(voltage_answer(0, bad)), actuation_verdict::non_finite);
    EXPECT_EQ(ex.faults(), bus::kFaultBadCommand);
    for (int k = 0; k < 100; ++k) {
      ex.advance();
      ex.fill(s);
    }
    const auto& x = ex.drive()->state();
    for (int i = 0; i < x.size(); ++i) ASSERT_TRUE(std::isfinite(x[i])) << i;
    EXPECT_EQ(x[sx::id_a], 0.0);
    EXPECT_FALSE(ex.drive()->inverter_enabled());
    EXPECT_EQ(s.fault_flags & bus::kFaultBadCommand, bus::kFaultBadCommand);
    EXPECT_NE(std::string(ex.drive()->trip_cause()).find("non-finite"), std::string::npos);
  }
}

TEST(ActuationGate, NanScalarActuationIsAFault) {
  plant_executive ex(test::config({{"machine", "first-order"}, {"k", 500}, {"p", 250}}), 1);
  scalar_sensors_t s{};
  ex.fill(s);
  scalar_actuation_t a{};
  a.answers_step = 0;
  a.u = std::numeric_limits<double>::quiet_NaN();
  a.enable = 1;
  EXPECT_EQ(ex.accept(a), actuation_verdict::non_finite);
  ex.advance();
  EXPECT_EQ(ex.first_order()->output(), 0.0);
  EXPECT_EQ(ex.faults(), bus::kFaultBadCommand);
}

TEST(ActuationGate, AnswerToAStepNeverPublishedIsAFault) {
  plant_executive ex(test::config(test::pmsm_json()), 1);
  phase_sensors_t s{};
  ex.fill(s);  // step 0 published
  EXPECT_EQ(ex.accept(voltage_answer(5, 1.0)), actuation_verdict::future_step);
  EXPECT_EQ(ex.faults(), bus::kFaultBadCommand);
}

TEST(ActuationGate, DuplicateAndReorderedAnswersAreDroppedNotIntegrated) {
  plant_executive ex(test::config(test::pmsm_json()), 1);
  phase_sensors_t s{};
  ex.fill(s);
  ASSERT_EQ(ex.accept(voltage_answer(0, 5.0)), actuation_verdict::accepted);
  EXPECT_EQ(ex.accept(voltage_answer(0, 99.0)), actuation_verdict::duplicate);
  ex.advance();
  ex.fill(s);
  ex.advance();  // step 1 integrates the answer to step 0 (5 V), not the duplicate's 99 V
  ex.fill(s);
  const double id_after = ex.drive()->state()[sx::id_a];
  EXPECT_NEAR(id_after, 10.0 * (1 - std::exp(-80e-6 * 250)), 1e-9);
  ASSERT_EQ(ex.accept(voltage_answer(2, 5.0)), actuation_verdict::accepted);
  EXPECT_EQ(ex.accept(voltage_answer(1, 5.0)), actuation_verdict::stale);  // arrived after step 2's
  EXPECT_EQ(ex.counters().duplicates, 1);
  EXPECT_EQ(ex.counters().stale, 1);
  EXPECT_EQ(ex.faults(), 0);
}

// Realtime semantics: the command of a period is taken at the period's start.
// An answer that arrives after that is too late for it; like a DSP whose
// interrupt overran, the inverter loads it at the next period start.
TEST(ActuationGate, AnswerArrivingAfterItsPeriodStartedActsOnePeriodLate) {
  plant_executive ex(test::config(test::pmsm_json()), 1);
  phase_sensors_t s{};
  ex.fill(s);
  ex.latch();  // period 0 starts (no command yet: the converter delay)
  ex.advance();
  ex.fill(s);
  ex.latch();  // period 1 starts before the answer to sensors 0 has arrived
  ASSERT_EQ(ex.accept(voltage_answer(0, 10.0)), actuation_verdict::accepted);
  ex.advance();  // period 1: inverter still disabled
  EXPECT_EQ(ex.drive()->state()[sx::id_a], 0.0);
  EXPECT_EQ(ex.counters().late_commands, 1);
  ex.fill(s);
  ex.latch();  // period 2: no answer to sensors 1 yet, the late answer to 0 is loaded
  ex.advance();
  EXPECT_NEAR(ex.drive()->state()[sx::id_a], 20.0 * (1 - std::exp(-80e-6 * 250)), 1e-9);
  EXPECT_EQ(ex.counters().late_commands, 2);
}

TEST(ActuationGate, UnknownCommandKindAndDutyOutOfRangeAreFaults) {
  plant_executive ex(test::config(test::pmsm_json()), 1);
  phase_sensors_t s{};
  ex.fill(s);
  auto a = voltage_answer(0, 1.0);
  a.command_kind = 7;
  EXPECT_EQ(ex.accept(a), actuation_verdict::out_of_range);
  plant_executive ex2(test::config(test::pmsm_json()), 1);
  ex2.fill(s);
  a.command_kind = 2;
  a.duty[0] = 1.5;
  EXPECT_EQ(ex2.accept(a), actuation_verdict::out_of_range);
  EXPECT_EQ(ex2.faults(), bus::kFaultBadCommand);
}

struct cli_result {
  int code;
  std::string out, err;
};
cli_result cli(std::vector<std::string> args) {
  args.insert(args.begin(), "plantsim");
  std::vector<const char*> argv;
  for (auto& a : args) argv.push_back(a.c_str());
  std::ostringstream out, err;
  const int code = run_cli(static_cast<int>(argv.size()), argv.data(), out, err);
  return {code, out.str(), err.str()};
}

TEST(CommandLine, BadValuesExitTwoWithErrorNamingTheFlag) {
  struct c {
    std::vector<std::string> args;
    std::string prefix;
  };
  for (const auto& t : std::vector<c>{
           {{"open-loop", "--preset", "ema-pmsm-10pp", "--vd", "abc", "--vq", "1", "--duration", "0.1"}, "error: --vd:"},
           {{"open-loop", "--preset", "ema-pmsm-10pp", "--vd", "0", "--vq", "nan", "--duration", "0.1"}, "error: --vq:"},
           {{"open-loop", "--preset", "ema-pmsm-10pp", "--vd", "0", "--vq", "1", "--duration", "-1"},
            "error: --duration:"},
           {{"open-loop", "--preset", "ema-pmsm-10pp", "--vd", "0", "--vq", "1"}, "error: --duration:"},
           {{"open-loop", "--preset", "nonexistent", "--vd", "0", "--vq", "1", "--duration", "1"}, "error: --preset:"},
           {{"open-loop", "--preset", "seed1-first-order", "--vd", "0", "--vq", "1", "--duration", "1"},
            "error: --preset:"},
           {{"open-loop", "--preset-file", "/nonexistent.json", "--vd", "0", "--vq", "1", "--duration", "1"},
            "error: --preset-file:"},
           {{"run", "--preset", "ema-pmsm-10pp", "--rig-id", "a.b", "--mode", "lockstep"}, "error: --rig-id:"},
           {{"run", "--preset", "ema-pmsm-10pp", "--rig-id", "r1", "--mode", "fast"}, "error: --mode:"},
           {{"run", "--preset", "ema-pmsm-10pp", "--rig-id", "r1", "--mode", "lockstep", "--steps", "0"},
            "error: --steps:"},
           {{"preset", "nope"}, "error: --preset:"},
       }) {
    const auto r = cli(t.args);
    EXPECT_EQ(r.code, 2) << t.args[0] << " " << r.err;
    EXPECT_EQ(r.err.rfind(t.prefix, 0), 0u) << r.err;
  }
}

TEST(CommandLine, OpenLoopPrintsTheFinalStateAsJson) {
  const auto r = cli({"open-loop", "--preset", "ema-pmsm-10pp", "--vd", "0", "--vq", "20", "--duration", "0.2"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* k : {"speed_rad_s", "id_a", "iq_a", "torque_nm", "time_s", "energy_in_j", "energy_residual_j"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_NEAR(j["time_s"].get<double>(), 0.2, 1e-12);
  EXPECT_GT(j["speed_rad_s"].get<double>(), 0.0);
}

}  // namespace
}  // namespace relayrig::plantsim

namespace relayrig::plantsim {
namespace {

// `plantsim run` without a controller (in-process memq:// bus): the lockstep
// plant re-publishes, then trips the watchdog on every step that needs an
// answer, disables the inverter, and still ends after --steps with a summary.
TEST(RunCommand, LockstepWithoutControllerTripsTheWatchdogAndEndsAfterSteps) {
  const auto r = cli({"run", "--preset", "ema-pmsm-10pp", "--rig-id", "t1", "--mode", "lockstep", "--lcm-url",
                      "memq://", "--steps", "3", "--timeout-us", "200", "--watchdog-timeouts", "2"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["steps"], 3);
  EXPECT_EQ(j["watchdog_trips"], 2);  // step 0 needs no answer (converter delay), steps 1 and 2 do
  EXPECT_EQ(j["timeouts"], 4);
  EXPECT_GE(j["retransmits"].get<int>(), 2);
  EXPECT_EQ(j["faults"].get<int>() & bus::kFaultWatchdog, bus::kFaultWatchdog);
}

TEST(RunCommand, RealtimeWithoutControllerHoldsTheLastCommandAndCountsLateCommands) {
  const auto r = cli({"run", "--preset", "seed1-first-order", "--rig-id", "t2", "--mode", "realtime", "--lcm-url",
                      "memq://", "--steps", "200"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["steps"], 200);
  // No converter delay: each period needs the answer to its own sensors, which
  // cannot arrive before the period starts; in realtime every command is late
  // (the first-order plant is meant for lockstep).
  EXPECT_EQ(j["late_commands"], 200);
  EXPECT_GT(j["elapsed_s"].get<double>(), 199 * 80e-6);  // paced by the wall clock
}

// No controller: no answer is ever taken in, so the realtime watchdog trips
// every --rt-watchdog-s (4 ms = 50 periods): at periods 50, 100, 150 and 200.
TEST(RunCommand, RealtimeWithoutControllerTripsTheWatchdogEveryWatchdogTime) {
  const auto r = cli({"run", "--preset", "ema-pmsm-10pp", "--rig-id", "t5", "--mode", "realtime", "--lcm-url",
                      "memq://", "--steps", "200", "--rt-watchdog-s", "0.004"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["steps"], 200);
  EXPECT_EQ(j["watchdog_trips"], 4);
  EXPECT_EQ(j["faults"].get<int>() & bus::kFaultWatchdog, bus::kFaultWatchdog);
}

TEST(RunCommand, RealtimeWatchdogTimeIsCheckedNamingTheFlag) {
  for (const char* bad : {"0", "nan", "61", "1x"}) {
    const auto r = cli({"run", "--preset", "ema-pmsm-10pp", "--rig-id", "t6", "--mode", "realtime", "--lcm-url",
                        "memq://", "--steps", "10", "--rt-watchdog-s", bad});
    EXPECT_EQ(r.code, 2) << bad;
    EXPECT_NE(r.err.find("--rt-watchdog-s"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(bad), std::string::npos) << r.err;
  }
}

TEST(RunCommand, RealtimeVerdictJudgesThePeriodsAfterTheAllowanceAgainstTheContract) {
  // 300 periods, the first 100 (8 ms) not judged; every command is late (no
  // controller), whatever the machine's load: the contract cannot be met, and
  // the verdict says which clause failed with its figure and its limit.
  const auto r = cli({"run", "--preset", "seed1-first-order", "--rig-id", "t3", "--mode", "realtime", "--lcm-url",
                      "memq://", "--steps", "300", "--rt-allowance-s", "0.008", "--rt-lateness-p99-us", "20000",
                      "--rt-missed-pct", "100", "--rt-overruns", "1000000"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto v = nlohmann::json::parse(r.out)["realtime"];
  EXPECT_EQ(v["allowance_periods"], 100);
  EXPECT_EQ(v["judged_periods"].get<int>() >= 200, true);
  EXPECT_EQ(v["late_commands"], 200);
  EXPECT_DOUBLE_EQ(v["late_commands_pct"].get<double>() * v["judged_periods"].get<double>(), 100.0 * 200);
  EXPECT_FALSE(v["met"].get<bool>());
  ASSERT_EQ(v["violations"].size(), 1u) << v.dump();
  EXPECT_NE(v["violations"][0].get<std::string>().find("late commands"), std::string::npos);
  EXPECT_NE(v["violations"][0].get<std::string>().find("> 1.000 %"), std::string::npos);
}

TEST(RunCommand, RealtimeContractFlagsAreCheckedNamingTheFlag) {
  const auto r = cli({"run", "--preset", "seed1-first-order", "--rig-id", "t4", "--mode", "realtime", "--lcm-url",
                      "memq://", "--steps", "10", "--rt-allowance-s", "-1"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--rt-allowance-s"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace relayrig::plantsim
