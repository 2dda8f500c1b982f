// The shared entry of tuner, plantsim and rig (cli/entry.hpp): one exit-code
// rule, one error line naming the flag and the value, --log-level, and log
// lines on stderr only (stdout is for the JSON).
#include <gtest/gtest.h>

#include <spdlog/spdlog.h>

#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli/entry.hpp"
#include "cli/validators.hpp"

namespace relayrig::cli {
namespace {

struct outcome {
  int code;
  std::string out, err;
};

// A program "probe" with one subcommand "go": --gain (required, > 0),
// --samples (whole, 1..100) and --fail none|usage|no-answer|other|stopped; "go" logs
// one line at each of info and warn and prints {"ok":true} on `out`.
outcome probe(std::vector<std::string> args) {
  CLI::App app{"probe", "probe"};
  app.require_subcommand(1);
  auto* go = app.add_subcommand("go", "do it");
  double gain = 0;
  int samples = 1;
  std::string fail = "none";
  std::vector<int> delays;
  go->add_option("--delays", delays, "delays")->delimiter(',');
  go->add_option("--gain", gain, "gain")->required()->check(positive_number());
  go->add_option("--samples", samples, "samples")->check(whole_number(1, 100));
  go->add_option("--fail", fail, "how to fail")->check(CLI::IsMember({"none", "usage", "no-answer", "other", "stopped"}));
  app.add_subcommand("stay", "do nothing");
  std::ostringstream out, err;
  go->callback([&] {
    spdlog::info("informing");
    spdlog::warn("careful");
    if (fail == "usage") throw usage_error("--gain", "expected a gain the plant can take");
    if (fail == "no-answer") throw no_answer("relay oscillation", "not settled");
    if (fail == "other") throw std::runtime_error("disk full");
    if (fail == "stopped") throw CLI::RuntimeError(130);
    out << "{\"ok\":true}\n";
  });
  args.insert(args.begin(), "build/bin/probe");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  const int code = run(app, static_cast<int>(argv.size()), argv.data(), out, err);
  return {code, out.str(), err.str()};
}

TEST(CliEntry, SuccessExitsZeroWithTheJsonOnOut) {
  const auto r = probe({"go", "--gain", "2"});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, "{\"ok\":true}\n");
  EXPECT_EQ(r.err, "");
}

TEST(CliEntry, HelpExitsZero) {
  const auto r = probe({"--help"});
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("--log-level"), std::string::npos) << r.out;
  EXPECT_NE(probe({"go", "--help"}).out.find("--gain"), std::string::npos);
}

// The error line is exactly one line, "error: <flag>: <what was expected>".
void expect_error(const outcome& r, int code, const std::string& line) {
  EXPECT_EQ(r.code, code) << r.err;
  EXPECT_EQ(r.err, "error: " + line + "\n");
  EXPECT_EQ(r.out, "");
}

TEST(CliEntry, BadValuesExitTwoNamingTheFlagAndTheValue) {
  expect_error(probe({"go", "--gain", "-1"}), 2, "--gain: expected a value > 0, got '-1'");
  expect_error(probe({"go", "--gain", "nan"}), 2, "--gain: expected a value > 0, got 'nan'");
  expect_error(probe({"go", "--gain", "1e3x"}), 2, "--gain: expected a value > 0, got '1e3x'");
  expect_error(probe({"go", "--gain", "1", "--samples", "2.5"}), 2,
               "--samples: expected a whole number in [1, 100], got '2.5'");
  expect_error(probe({"go", "--gain", "1", "--samples", "101"}), 2,
               "--samples: expected a whole number in [1, 100], got '101'");
  const auto member = probe({"go", "--gain", "1", "--fail", "loudly"});
  EXPECT_EQ(member.code, 2);
  EXPECT_EQ(member.err.rfind("error: --fail: ", 0), 0u) << member.err;
  EXPECT_NE(member.err.find("loudly"), std::string::npos) << member.err;
}

// A value CLI11 cannot convert to the option's type (no validator ran) is named the same way.
TEST(CliEntry, UnconvertibleValuesExitTwoNamingTheFlagAndTheValue) {
  expect_error(probe({"go", "--gain", "1", "--delays", "1,a"}), 2,
               "--delays: expected a value of the option's type (see --help), got '1,a'");
}

TEST(CliEntry, MissingFlagsSubcommandsAndStrayArgumentsExitTwoInTheSameForm) {
  expect_error(probe({"go"}), 2, "--gain: required");
  expect_error(probe({}), 2, "subcommand: expected one of go, stay");
  expect_error(probe({"go", "--gain", "1", "--gian", "2"}), 2, "--gian 2: unexpected argument (see --help)");
}

TEST(CliEntry, CallbackFailuresMapToOneExitCodeRule) {
  expect_error(probe({"go", "--gain", "1", "--log-level", "off", "--fail", "usage"}), 2,
               "--gain: expected a gain the plant can take");
  expect_error(probe({"go", "--gain", "1", "--log-level", "off", "--fail", "no-answer"}), 3,
               "relay oscillation: not settled");
  expect_error(probe({"go", "--gain", "1", "--log-level", "off", "--fail", "other"}), 1, "disk full");
}

TEST(CliEntry, ACommandThatPrintedItsOutcomeEndsWithTheCodeItChose) {
  const auto r = probe({"go", "--gain", "1", "--log-level", "off", "--fail", "stopped"});
  EXPECT_EQ(r.code, 130);
  EXPECT_EQ(r.err, "");
}

TEST(CliEntry, BadLogLevelExitsTwoNamingTheFlag) {
  const auto r = probe({"--log-level", "loud", "go", "--gain", "1"});
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.rfind("error: --log-level: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("loud"), std::string::npos) << r.err;
  EXPECT_EQ(r.out, "");
}

// Log lines are written by spdlog to the process's stderr (not to `err`, which
// carries only the error line), named after program and subcommand, filtered
// by --log-level given before or after the subcommand.
TEST(CliEntry, LogLinesGoToStderrAtTheChosenLevelNeverToStdout) {
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  const auto info = probe({"go", "--gain", "1"});
  const std::string info_stderr = testing::internal::GetCapturedStderr();
  const std::string info_stdout = testing::internal::GetCapturedStdout();
  EXPECT_EQ(info.code, 0);
  EXPECT_EQ(info_stderr, "probe go: [info] informing\nprobe go: [warning] careful\n");
  EXPECT_EQ(info_stdout, "");

  for (const auto& args : std::vector<std::vector<std::string>>{{"go", "--gain", "1", "--log-level", "warn"},
                                                                {"--log-level", "warn", "go", "--gain", "1"}}) {
    testing::internal::CaptureStdout();
    testing::internal::CaptureStderr();
    const auto warn = probe(args);
    const std::string warn_stderr = testing::internal::GetCapturedStderr();
    const std::string warn_stdout = testing::internal::GetCapturedStdout();
    EXPECT_EQ(warn.code, 0) << warn.err;
    EXPECT_EQ(warn_stderr, "probe go: [warning] careful\n");
    EXPECT_EQ(warn_stdout, "");
  }

  testing::internal::CaptureStderr();
  EXPECT_EQ(probe({"go", "--gain", "1", "--log-level", "off"}).code, 0);
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
}

}  // namespace
}  // namespace relayrig::cli
