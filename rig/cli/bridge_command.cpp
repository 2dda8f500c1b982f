// rig bridge: a board on a serial line joins the bus (firmware/link/bridge_runner.hpp,
// docs/real-dsp.md "Serial line"); this is only its command line.
#include <cstdio>

#include "bus/contract.hpp"
#include "firmware/link/bridge_runner.hpp"
#include "rig/cli/commands.hpp"

namespace relayrig::rig::cli {

void add_bridge_command(CLI::App& app, const std::atomic<bool>& stop) {
  auto opt = std::make_shared<fwlink::bridge_options>();
  opt->lcm_url = bus::kDefaultLcmUrl;
  auto* cmd = app.add_subcommand("bridge", "Relay one rig's messages between the bus and a board on a serial line");
  cmd->add_option("--serial", opt->serial_device, "serial device of the board, e.g. /dev/ttyUSB0")->required();
  cmd->add_option("--rig-id", opt->rig_id, "rig id (channels RIG.<id>.*)")->required();
  cmd->add_option("--baud", opt->baud, "serial line rate [baud]")->capture_default_str();
  cmd->add_option("--lcm-url", opt->lcm_url, "udpm://<group>:<port>?ttl=<n>")->capture_default_str();
  cmd->add_option("--idle-exit", opt->idle_exit_s, "stop after this long without frames from the board [s]")
      ->check(CLI::NonNegativeNumber);
  cmd->callback([opt, &stop] {
    try {
      std::printf("%s\n", fwlink::run_bridge(*opt, stop).dump().c_str());
    } catch (const std::invalid_argument& e) {
      throw CLI::ValidationError(e.what());
    }
  });
}

}  // namespace relayrig::rig::cli
