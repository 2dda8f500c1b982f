// The threads of `rig ctrl --realtime` (docs/realtime.md, "Threads"): the
// real-time thread takes SCHED_FIFO and its CPU; the housekeeping thread
// (commands, acknowledgements, heartbeats, logging) must take neither. It used
// to be started after the real-time set-up and inherited both: it then ran at
// the controller's SCHED_FIFO priority on the real-time CPU.
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "firmware/service.hpp"

namespace relayrig::firmware {
namespace {

constexpr const char* kUrl = "udpm://239.255.76.67:7667?ttl=0";

// The thread of this process named `name`, or -1.
pid_t thread_named(const std::string& name) {
  for (const auto& task : std::filesystem::directory_iterator("/proc/self/task")) {
    std::ifstream comm(task.path() / "comm");
    std::string n;
    std::getline(comm, n);
    if (n == name) return static_cast<pid_t>(std::stol(task.path().filename().string()));
  }
  return -1;
}

int cpus_of(pid_t tid) {
  cpu_set_t set;
  CPU_ZERO(&set);
  return sched_getaffinity(tid, sizeof set, &set) == 0 ? CPU_COUNT(&set) : -1;
}

TEST(ControllerServiceThreads, TheHousekeepingThreadTakesNeitherTheRealtimePolicyNorItsCpu) {
  const int process_cpus = cpus_of(0);
  std::atomic<bool> stop{false};
  service_options o;
  o.rig_id = "svc-threads";
  o.lcm_url = kUrl;
  o.realtime_plant = true;
  o.rt.fifo_priority = 1;  // the lowest: the thread only waits (no plant), for well under a second
  o.rt.cpu = 0;
  controller_service service(o, stop);
  std::atomic<pid_t> rt_tid{-1};
  service_summary summary;
  std::thread rt([&] {
    rt_tid = static_cast<pid_t>(syscall(SYS_gettid));
    summary = service.run();
  });
  // Until the real-time thread has its set-up (or was refused it), bounded.
  pid_t housekeeping = -1;
  int rt_policy = -1;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (std::chrono::steady_clock::now() < give_up) {
    housekeeping = thread_named(kHousekeepingThreadName);
    if (rt_tid.load() > 0) rt_policy = sched_getscheduler(rt_tid.load());
    if (housekeeping > 0 && rt_policy == SCHED_FIFO && cpus_of(rt_tid.load()) == 1) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const int housekeeping_policy = housekeeping > 0 ? sched_getscheduler(housekeeping) : -2;
  const int housekeeping_cpus = housekeeping > 0 ? cpus_of(housekeeping) : -2;
  stop = true;
  rt.join();
  if (!summary.rt.fifo.granted) GTEST_SKIP() << "SCHED_FIFO refused here (" << summary.rt.fifo.refused << ")";
  ASSERT_GT(housekeeping, 0) << "no thread named " << kHousekeepingThreadName;
  EXPECT_EQ(rt_policy, SCHED_FIFO);
  EXPECT_EQ(housekeeping_policy, SCHED_OTHER);
  EXPECT_EQ(housekeeping_cpus, process_cpus);
}

}  // namespace
}  // namespace relayrig::firmware
