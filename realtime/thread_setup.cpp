#include "realtime/thread_setup.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>

#include <cerrno>
#include <cstring>

namespace relayrig::realtime {
namespace {

void note(grant& g, bool ok) {
  g.asked = true;
  g.granted = ok;
  if (!ok) g.refused = std::strerror(errno);
}

}  // namespace

int default_realtime_cpu() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) != 0 || CPU_COUNT(&set) < 2) return -1;
  int last = -1;
  for (int c = 0; c < CPU_SETSIZE; ++c)
    if (CPU_ISSET(c, &set)) last = c;
  return last;
}

thread_grant apply_to_this_thread(const thread_request& r) {
  thread_grant g;
  g.fifo_priority = r.fifo_priority;
  g.cpu = r.cpu;
  g.timer_slack_ns = r.timer_slack_ns;
  if (r.timer_slack_ns > 0)
    note(g.timer_slack, prctl(PR_SET_TIMERSLACK, static_cast<unsigned long>(r.timer_slack_ns)) == 0);
  if (r.lock_memory) note(g.memory, mlockall(MCL_CURRENT | MCL_FUTURE) == 0);
  if (r.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    if (r.cpu < CPU_SETSIZE) CPU_SET(static_cast<std::size_t>(r.cpu), &set);
    const int e = r.cpu < CPU_SETSIZE ? pthread_setaffinity_np(pthread_self(), sizeof set, &set) : EINVAL;
    errno = e;
    note(g.affinity, e == 0);
  }
  if (r.fifo_priority > 0) {
    sched_param sp{};
    sp.sched_priority = r.fifo_priority;
    const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    errno = e;
    note(g.fifo, e == 0);
  }
  return g;
}

std::string thread_grant::warnings() const {
  std::string w;
  auto add = [&](const grant& x, const std::string& what, const char* consequence) {
    if (!x.asked || x.granted) return;
    if (!w.empty()) w += "; ";
    w += what + " refused (" + x.refused + "): " + consequence;
  };
  add(timer_slack, "PR_SET_TIMERSLACK " + std::to_string(timer_slack_ns) + " ns", "wake-ups ~50 us late");
  add(memory, "mlockall", "page faults may delay periods");
  add(affinity, "CPU affinity " + std::to_string(cpu), "the thread may run on any CPU");
  add(fifo, "SCHED_FIFO priority " + std::to_string(fifo_priority), "running SCHED_OTHER");
  return w;
}

}  // namespace relayrig::realtime
