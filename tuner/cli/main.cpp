// tuner: the relay auto-tuning and PI design CLI (README, "tuner").
// Prints one JSON object on stdout and exits 0; exits 2 for bad input and 3 when
// a well-posed computation has no answer, with one "error: ..." line on stderr.
#include <cstdio>
#include <exception>

#include "tuner/cli/commands.hpp"
#include "tuner/cli/common.hpp"

int main(int argc, char** argv) {
  using namespace relayrig::tuner::cli;
  CLI::App app{"RelayRig tuner: relay auto-tuning (Wang et al. 2014) and Lambert-W / Smith PI design (Gerov and "
               "Jovanovic) for first-order plants with dead time"};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Print help for every subcommand");
  add_relay_commands(app);
  add_design_commands(app);
  add_reproduce_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const bad_input& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const no_answer& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: internal: %s\n", e.what());
    return 1;
  }
  return 0;
}
