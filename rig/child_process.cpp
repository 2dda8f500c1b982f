#include "rig/child_process.hpp"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>

#include <stdexcept>
#include <thread>

extern char** environ;

namespace relayrig::rig {

child_process::child_process(std::vector<std::string> argv, bool stdout_to_stderr) : name_(argv.at(0)) {
  std::vector<char*> args;
  for (auto& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  // fork + exec rather than posix_spawn, for PR_SET_PDEATHSIG: a child is sent
  // SIGTERM when this process dies by any means (SIGKILL included), so that no
  // plant or controller outlives the command that started it. Between fork and
  // exec only async-signal-safe calls (the parent may have threads).
  const pid_t parent = getpid();
  int ready[2];
  if (pipe2(ready, O_CLOEXEC) != 0) throw std::runtime_error("cannot start '" + name_ + "': pipe failed");
  pid_ = fork();
  if (pid_ < 0) {
    close(ready[0]), close(ready[1]);
    pid_ = -1;
    throw std::runtime_error("cannot start '" + name_ + "': fork failed");
  }
  if (pid_ == 0) {
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(127);  // the parent died before prctl took effect
    if (stdout_to_stderr) dup2(STDERR_FILENO, STDOUT_FILENO);
    execve(args[0], args.data(), environ);
    const char failed = 1;
    (void)!write(ready[1], &failed, 1);  // exec failed: tell the parent
    _exit(127);
  }
  close(ready[1]);
  char failed = 0;
  const ssize_t n = read(ready[0], &failed, 1);  // 0 bytes: the pipe closed on a successful exec
  close(ready[0]);
  if (n == 1) {
    waitpid(pid_, &status_, 0);
    pid_ = -1;
    throw std::runtime_error("cannot start '" + name_ + "'");
  }
}

child_process::~child_process() { stop(); }

bool child_process::running() {
  if (pid_ <= 0) return false;
  if (waitpid(pid_, &status_, WNOHANG) == pid_) {
    pid_ = -1;
    return false;
  }
  return true;
}

int child_process::stop(std::chrono::milliseconds grace) {
  if (running()) {
    kill(pid_, SIGTERM);
    const auto deadline = std::chrono::steady_clock::now() + grace;
    while (running() && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (running()) {
      kill(pid_, SIGKILL);
      waitpid(pid_, &status_, 0);
      pid_ = -1;
    }
  }
  return WIFEXITED(status_) ? WEXITSTATUS(status_) : -WTERMSIG(status_);
}

std::string executable_dir() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return ".";
  std::string p(buf, static_cast<std::size_t>(n));
  return p.substr(0, p.rfind('/'));
}

}  // namespace relayrig::rig
