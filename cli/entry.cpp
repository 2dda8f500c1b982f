#include "cli/entry.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <memory>
#include <vector>

namespace relayrig::cli {
namespace {

const std::vector<std::string> kLogLevels = {"trace", "debug", "info", "warn", "error", "off"};

// One stderr sink, the program (and subcommand) name and the level on every
// line: "rig ctrl: [warning] ...". stdout stays for the JSON.
void use_stderr_logger(const std::string& name, spdlog::level::level_enum level) {
  auto logger = std::make_shared<spdlog::logger>(name, std::make_shared<spdlog::sinks::stderr_sink_mt>());
  logger->set_pattern("%n: [%l] %v");
  logger->set_level(level);
  spdlog::set_default_logger(std::move(logger));
}

// "tuner", or "rig ctrl" once the subcommand is known.
std::string program_name(const CLI::App& app) {
  std::string name = std::filesystem::path(app.get_name()).filename().string();
  for (const CLI::App* a = &app; !a->get_subcommands().empty();) {
    a = a->get_subcommands().front();
    name += " " + a->get_name();
  }
  return name;
}

void fall_through(CLI::App& app) {
  for (CLI::App* sub : app.get_subcommands(std::function<bool(CLI::App*)>{})) {
    sub->fallthrough();
    fall_through(*sub);
  }
}

const CLI::Option* missing_required(const CLI::App& app) {
  for (const CLI::Option* o : app.get_options())
    if (o->get_required() && o->count() == 0) return o;
  for (const CLI::App* sub : app.get_subcommands())
    if (const CLI::Option* o = missing_required(*sub)) return o;
  return nullptr;
}

// CLI11's own sentences for a missing flag ("--wn is required"), a missing
// subcommand and unexpected arguments, in the contract's "<flag>: <expected>"
// form. Validation errors already have it ("--omega: expected a value > 0, got '-1'").
std::string message_of(const CLI::App& app, const CLI::ParseError& e) {
  const std::string what = e.what();
  if (dynamic_cast<const CLI::RequiredError*>(&e)) {
    if (const CLI::Option* o = missing_required(app)) return o->get_name() + ": required";
    if (app.get_subcommands().empty() && app.get_require_subcommand_min() > 0) {
      std::vector<std::string> names;
      for (const CLI::App* sub : app.get_subcommands(std::function<bool(const CLI::App*)>{}))
        names.push_back(sub->get_name());
      return fmt::format("subcommand: expected one of {}", fmt::join(names, ", "));
    }
  }
  if (dynamic_cast<const CLI::ExtrasError*>(&e)) {
    const std::vector<std::string> extras = app.remaining(/*recurse=*/true);  // in the order given
    if (!extras.empty()) return fmt::format("{}: unexpected argument (see --help)", fmt::join(extras, " "));
  }
  if (dynamic_cast<const CLI::ConversionError*>(&e)) {  // "Could not convert: --delays = a"
    const std::string prefix = "Could not convert: ";
    const auto eq = what.find(" = ");
    if (what.rfind(prefix, 0) == 0 && eq != std::string::npos)
      return fmt::format("{}: expected a value of the option's type (see --help), got '{}'",
                         what.substr(prefix.size(), eq - prefix.size()), what.substr(eq + 3));
  }
  return what;
}

}  // namespace

int run(CLI::App& app, int argc, const char* const* argv, std::ostream& out, std::ostream& err) {
  auto level_name = std::make_shared<std::string>("info");  // outlives run() with the app's callback
  app.add_option("--log-level", *level_name, "log messages on stderr at this level and above")
      ->check(CLI::IsMember(kLogLevels))
      ->capture_default_str();
  fall_through(app);  // --log-level is accepted after the subcommand too
  use_stderr_logger(std::filesystem::path(argv[0]).filename().string(), spdlog::level::info);
  app.parse_complete_callback(
      [&app, level_name] { use_stderr_logger(program_name(app), spdlog::level::from_str(*level_name)); });
  try {
    app.parse(argc, argv);
    return kSuccess;
  } catch (const CLI::Success& e) {  // --help, --help-all
    return app.exit(e, out, err);
  } catch (const CLI::RuntimeError& e) {  // the command printed its outcome and chose its code
    return e.get_exit_code();
  } catch (const CLI::ParseError& e) {
    err << "error: " << message_of(app, e) << "\n";
    return kBadInput;
  } catch (const usage_error& e) {
    err << "error: " << e.what() << "\n";
    return kBadInput;
  } catch (const no_answer& e) {
    err << "error: " << e.what() << "\n";
    return kNoAnswer;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return kFailure;
  }
}

}  // namespace relayrig::cli
