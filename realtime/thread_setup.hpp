#pragma once
// What a real-time thread asks of the kernel before its loop, and what it got
// (docs/realtime.md, "Threads"): SCHED_FIFO, mlockall and CPU affinity are
// asked for by the request (the command lines ask for SCHED_FIFO and a CPU by
// default, below) and may be refused (no CAP_SYS_NICE, a container's limits); a refusal
// is reported, never fatal, and the run's summary says what was asked and what
// was granted. Timer slack of 1 us is always asked: the default 50 us makes a
// clock_nanosleep to an absolute deadline wake ~50-76 us late on this VM.
// Not real-time: call once, before the loop, from the thread to set up.
#include <cstdint>
#include <string>

namespace relayrig::realtime {

struct thread_request {
  int fifo_priority = 0;               // SCHED_FIFO at this priority, 1-99 (0: not asked)
  bool lock_memory = false;            // mlockall(MCL_CURRENT | MCL_FUTURE) of the whole process
  int cpu = -1;                        // pin the calling thread to this CPU (-1: not asked)
  std::int64_t timer_slack_ns = 1000;  // [ns] PR_SET_TIMERSLACK (0: not asked)
};

// One request's outcome: asked, granted, and the kernel's reason if refused.
struct grant {
  bool asked = false;
  bool granted = false;
  std::string refused;  // strerror of the refusal, empty if granted or not asked
};

struct thread_grant {
  grant fifo;             // SCHED_FIFO
  grant memory;           // mlockall
  grant affinity;         // sched_setaffinity
  grant timer_slack;      // PR_SET_TIMERSLACK
  int fifo_priority = 0;  // as asked
  int cpu = -1;           // as asked
  std::int64_t timer_slack_ns = 0;
  // "SCHED_FIFO priority 10 refused (Operation not permitted): running SCHED_OTHER; ..." for
  // every request refused; empty when all were granted.
  std::string warnings() const;
};

// The defaults of a realtime run's command line (docs/realtime.md, "Defaults"):
// SCHED_FIFO, asked and reported, running SCHED_OTHER where refused; and the
// plant's and the controller's real-time threads on one CPU, the last the
// process may use, the rest left to everything else. The controller's priority
// is above the plant's: the plant's sensors wake it at once, its step runs
// inside the plant's period, and the plant's spin before its deadline is never
// interrupted. Measured here: two vCPUs that both wake every period are stalled
// by the host about 20 times as often as one (docs/realtime.md, "Placement").
inline constexpr int kPlantFifoPriority = 80;
inline constexpr int kControllerFifoPriority = 81;
// -1 (not pinned) when the process may use fewer than two CPUs.
int default_realtime_cpu();

// Applies `r` to the calling thread (and, for mlockall, the process).
thread_grant apply_to_this_thread(const thread_request& r);

}  // namespace relayrig::realtime
