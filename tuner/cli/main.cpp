// tuner: the relay auto-tuning and PI design CLI (README, "tuner").
// Prints one JSON object on stdout and exits 0; exits 2 for bad input and 3 when
// a well-posed computation has no answer, with one "error: ..." line on stderr
// (the shared entry, cli/entry.hpp).
#include "cli/entry.hpp"
#include "tuner/cli/commands.hpp"

int main(int argc, char** argv) {
  using namespace relayrig::tuner::cli;
  CLI::App app{
      "RelayRig tuner: relay auto-tuning (Wang et al. 2014) and Lambert-W / Smith PI design (Gerov and "
      "Jovanovic) for first-order plants with dead time",
      "tuner"};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Print help for every subcommand");
  add_relay_commands(app);
  add_design_commands(app);
  add_reproduce_command(app);
  return relayrig::cli::run(app, argc, argv);
}
