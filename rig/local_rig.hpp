#pragma once
// A rig on this host for commands that bring their own (`rig accept
// --spawn-local`; later `rig tune --spawn-local`): plantsim and the emulated
// controller (`rig ctrl`) as separate child processes on the bus, under a rig
// id of their own, stopped and reaped when the local_rig goes (and sent SIGTERM
// by the kernel if this process dies first: rig/child_process.hpp), so that
// every exit path leaves neither running. The controller is built for the
// preset's pole pairs. Not real-time.
#include <memory>
#include <string>
#include <vector>

#include "rig/child_process.hpp"

namespace relayrig::rig {

struct local_rig_options {
  std::string preset;                  // plantsim preset
  std::string lcm_url;
  std::string rig_id;                  // "" : unique_local_rig_id()
  std::vector<std::string> ctrl_args;  // extra `rig ctrl` flags (--defect NAME, --firmware-id ID)
  std::string bin_dir;                 // where plantsim and rig are; "" : this executable's directory
  // The pair's lockstep exchange on sockets of their own ("udp", on a udpm bus:
  // bus/udp_bus.hpp, about twice liblcm's steps per second) or on liblcm ("lcm").
  // Both ends are this rig's, so they agree; nothing else reads those channels.
  std::string lockstep_transport = "udp";
};

// The pole pairs of a plantsim preset (`plantsim preset NAME`), which the
// emulated firmware is built for (`rig ctrl --pole-pairs`); 0 for a plant
// without them. Throws std::invalid_argument naming the preset if plantsim has none.
int preset_pole_pairs(const std::string& bin_dir, const std::string& preset);

// "local-<pid>-<n>": unique among the rigs of this host's processes.
std::string unique_local_rig_id(int n);

class local_rig {
 public:
  // Starts both; throws naming the program that could not start.
  explicit local_rig(local_rig_options options);
  ~local_rig();  // the controller, then the plant: SIGTERM, SIGKILL after 1 s, reaped
  local_rig(const local_rig&) = delete;
  local_rig& operator=(const local_rig&) = delete;

  const std::string& rig_id() const { return options_.rig_id; }
  // Both processes still run.
  bool running();

 private:
  local_rig_options options_;
  std::unique_ptr<child_process> plant_;
  std::unique_ptr<child_process> ctrl_;
};

}  // namespace relayrig::rig
