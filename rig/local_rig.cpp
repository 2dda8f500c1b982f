#include "rig/local_rig.hpp"

#include "bus/auth.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <stdexcept>

namespace relayrig::rig {

int preset_pole_pairs(const std::string& bin_dir, const std::string& preset) {
  // `plantsim preset NAME` prints the preset as JSON (no shell: the name is an argument).
  int out[2];
  if (pipe(out) != 0) throw std::runtime_error("plantsim preset: cannot make a pipe");
  const std::string program = bin_dir + "/plantsim";
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("plantsim preset: cannot fork");
  if (pid == 0) {
    dup2(out[1], STDOUT_FILENO);
    close(out[0]);
    close(out[1]);
    execl(program.c_str(), program.c_str(), "preset", preset.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out[1]);
  std::string text;
  char buf[4096];
  for (ssize_t n; (n = read(out[0], buf, sizeof buf)) > 0;) text.append(buf, static_cast<std::size_t>(n));
  close(out[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::invalid_argument("preset: plantsim has no preset \"" + preset + "\" (plantsim preset lists them)");
  const auto j = nlohmann::json::parse(text, nullptr, false);
  return j.is_object() && j.value("pole_pairs", 0) > 0 ? j.value("pole_pairs", 0) : 0;
}

std::string unique_local_rig_id(int n) { return "local-" + std::to_string(getpid()) + "-" + std::to_string(n); }

local_rig::local_rig(local_rig_options o) : options_(std::move(o)) {
  static int count = 0;
  if (options_.rig_id.empty()) options_.rig_id = unique_local_rig_id(count++);
  const std::string bin = options_.bin_dir.empty() ? executable_dir() : options_.bin_dir;
  std::vector<std::string> plant{bin + "/plantsim", "run", "--preset", options_.preset, "--rig-id", options_.rig_id,
                                 "--mode", "lockstep", "--lcm-url", options_.lcm_url,
                                 "--lockstep-transport", options_.lockstep_transport};
  std::vector<std::string> ctrl{bin + "/rig", "ctrl", "--rig-id", options_.rig_id, "--lcm-url", options_.lcm_url,
                                "--lockstep-transport", options_.lockstep_transport};
  // The rig speaks this process's bus key (--bus-key), if it has one: its file, not its bytes, on the command line.
  if (const auto key = bus::process_bus_key()) {
    // A key from bytes has no file to pass: the rig would run without it and refuse every message signed with it.
    if (key->path().empty()) throw std::invalid_argument("local rig: this process's bus key has no file to pass on");
    for (auto* args : {&plant, &ctrl}) args->insert(args->end(), {"--bus-key", key->path()});
  }
  plant_ = std::make_unique<child_process>(plant, true);
  // The emulated firmware is built for the machine's nameplate, as a real DSP's is.
  if (const int pp = preset_pole_pairs(bin, options_.preset); pp > 0) {
    ctrl.push_back("--pole-pairs");
    ctrl.push_back(std::to_string(pp));
  }
  ctrl.insert(ctrl.end(), options_.ctrl_args.begin(), options_.ctrl_args.end());
  ctrl_ = std::make_unique<child_process>(ctrl, true);
}

local_rig::~local_rig() {
  if (ctrl_) ctrl_->stop();
  if (plant_) plant_->stop();
}

bool local_rig::running() { return plant_ && ctrl_ && plant_->running() && ctrl_->running(); }

}  // namespace relayrig::rig
