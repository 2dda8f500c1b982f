#include "rig/local_rig.hpp"

#include <unistd.h>

namespace relayrig::rig {

std::string unique_local_rig_id(int n) { return "local-" + std::to_string(getpid()) + "-" + std::to_string(n); }

local_rig::local_rig(local_rig_options o) : options_(std::move(o)) {
  static int count = 0;
  if (options_.rig_id.empty()) options_.rig_id = unique_local_rig_id(count++);
  const std::string bin = options_.bin_dir.empty() ? executable_dir() : options_.bin_dir;
  plant_ = std::make_unique<child_process>(std::vector<std::string>{bin + "/plantsim", "run", "--preset", options_.preset,
                                                                    "--rig-id", options_.rig_id, "--mode", "lockstep",
                                                                    "--lcm-url", options_.lcm_url},
                                         true);
  std::vector<std::string> ctrl{bin + "/rig", "ctrl", "--rig-id", options_.rig_id, "--lcm-url", options_.lcm_url};
  ctrl.insert(ctrl.end(), options_.ctrl_args.begin(), options_.ctrl_args.end());
  ctrl_ = std::make_unique<child_process>(ctrl, true);
}

local_rig::~local_rig() {
  if (ctrl_) ctrl_->stop();
  if (plant_) plant_->stop();
}

bool local_rig::running() { return plant_ && ctrl_ && plant_->running() && ctrl_->running(); }

}  // namespace relayrig::rig
