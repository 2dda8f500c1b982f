#pragma once
// Starts a program as a separate process (for tests that cross process
// boundaries over the real LCM provider) and collects its exit status and
// standard output. Bounded: wait() kills the child after its timeout.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace relayrig::testing {

class child_process {
 public:
  explicit child_process(std::vector<std::string> argv) {
    int out[2];
    if (pipe(out) != 0) throw std::runtime_error("pipe failed");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, out[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&fa, out[0]);
    std::vector<char*> args;
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    const int rc = posix_spawn(&pid_, args[0], &fa, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    close(out[1]);
    stdout_fd_ = out[0];
    if (rc != 0) {
      close(stdout_fd_);
      throw std::runtime_error("cannot start " + argv[0]);
    }
  }
  ~child_process() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (stdout_fd_ >= 0) close(stdout_fd_);
  }
  child_process(const child_process&) = delete;
  child_process& operator=(const child_process&) = delete;

  // True until the process has exited (then wait() returns its status at once).
  bool running() {
    if (exited_) return false;
    drain();
    exited_ = waitpid(pid_, &status_, WNOHANG) == pid_;
    return !exited_;
  }

  // Waits for the exit (SIGKILL after `timeout`); returns the exit code, or -signal.
  int wait(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    int status = status_;
    for (;;) {
      drain();
      if (exited_) break;
      const pid_t r = waitpid(pid_, &status, WNOHANG);
      if (r == pid_) break;
      if (std::chrono::steady_clock::now() > deadline) {
        kill(pid_, SIGKILL);
        waitpid(pid_, &status, 0);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    pid_ = -1;
    drain();
    return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
  }
  const std::string& output() const { return output_; }
  void terminate() { send(SIGTERM); }
  // Sends a signal (SIGINT, SIGKILL, SIGSTOP, SIGCONT, ...) while the child runs.
  void send(int signal_number) {
    if (pid_ > 0 && !exited_) kill(pid_, signal_number);
  }
  pid_t pid() const { return pid_; }

 private:
  void drain() {
    char buf[4096];
    for (;;) {
      fd_set set;
      FD_ZERO(&set);
      FD_SET(stdout_fd_, &set);
      timeval tv{0, 0};
      if (select(stdout_fd_ + 1, &set, nullptr, nullptr, &tv) <= 0) return;
      const ssize_t n = read(stdout_fd_, buf, sizeof buf);
      if (n <= 0) return;
      output_.append(buf, static_cast<std::size_t>(n));
    }
  }
  pid_t pid_ = -1;
  bool exited_ = false;  // reaped by running()
  int status_ = 0;
  int stdout_fd_ = -1;
  std::string output_;
};

// An LCM URL for tests: RELAYRIG_TEST_LCM_URL, or the default group on a port of
// this test process's own (./rig.sh test runs the suite in a private network
// namespace). Every socket on a group and port receives all of its datagrams, so
// a shared port let a neighbour's flood (crafted datagrams, 10,000-step
// exchanges) overflow a starved receiver's buffer under -j2 and a CPU hog: a
// publish test then lost half of its 500 messages. The children a test starts
// get this URL on their command line.
inline std::string test_lcm_url() {
  if (const char* u = std::getenv("RELAYRIG_TEST_LCM_URL")) return u;
  return "udpm://239.255.76.67:" + std::to_string(17000 + getpid() % 20000) + "?ttl=0&recv_buf_size=2097152";
}

// A rig id unique to this test process, so that parallel tests on one bus do
// not hear each other.
inline std::string unique_rig_id(const std::string& prefix) {
  return prefix + "-" + std::to_string(getpid());
}

}  // namespace relayrig::testing
