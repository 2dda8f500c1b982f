#pragma once
// The processes of a rig started by `rig demo` and `rig accept --spawn-local`:
// each a separate program on the bus (as on a real bench), stopped with SIGTERM
// and then SIGKILL, and sent SIGTERM by the kernel if this process dies first.
#include <sys/types.h>

#include <chrono>
#include <string>
#include <vector>

namespace relayrig::rig {

class child_process {
 public:
  // Starts argv[0] (a path) with its stdout/stderr inherited (its stdout onto
  // this process's stderr with `stdout_to_stderr`, so that a command whose
  // stdout is its report keeps it clean); throws naming the program.
  explicit child_process(std::vector<std::string> argv, bool stdout_to_stderr = false);
  ~child_process();  // stop(1 s)
  child_process(const child_process&) = delete;
  child_process& operator=(const child_process&) = delete;

  bool running();
  // SIGTERM, then SIGKILL after `grace`; returns the exit code (or -signal).
  int stop(std::chrono::milliseconds grace = std::chrono::milliseconds(1000));
  const std::string& name() const { return name_; }

 private:
  pid_t pid_ = -1;
  int status_ = 0;
  std::string name_;
};

// Directory of the running executable (to find its sibling programs in build/bin).
std::string executable_dir();

}  // namespace relayrig::rig
