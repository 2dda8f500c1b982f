#pragma once
// `rig ctrl`: the emulated controller under test on the bus. Answers the
// plant's sensors in lockstep (phase or single-channel messages, whichever the
// plant sends), takes mode commands on CTRL_CMD and acknowledges them on
// CTRL_ACK, streams the full-rate test record on RECORD and a heartbeat.
//
// Threads: the calling thread is the real-time one. It owns the transport that
// carries only sensors, actuation and the test record (an LCM instance, or with
// a plant paced by the wall clock on a udpm bus a UDP socket of its own that it
// busy-polls: bus/udp_bus.hpp, docs/realtime.md), and does nothing but the
// step, the record and the latching of commands at a step boundary. A
// housekeeping thread owns an LCM instance for commands, acknowledgements and
// the heartbeat; the two meet in wait-free queues (realtime/spsc_queue.hpp).
//
// Lease: every mode but MODE_DISABLED ends by itself unless its sender re-sends
// it (same request_id) within its lease. The housekeeping thread stores the
// renewal deadline in an atomic; the real-time thread compares it with the
// monotonic clock at every step boundary and disarms there.
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "bus/auth.hpp"
#include "firmware/controller.hpp"
#include "realtime/thread_setup.hpp"

namespace relayrig::firmware {

struct service_options {
  std::string rig_id;
  std::string lcm_url;
  controller_config firmware{};
  // Stop after this many control steps (0 = run until stopped); for tests/benchmarks.
  std::int64_t max_steps = 0;
  // Stop after this long without any sensor message once stepping began (0 = never) [s].
  double idle_exit_s = 0.0;
  // The plant is paced by the wall clock (plantsim --mode realtime): answer the
  // newest sensors and skip lost steps instead of waiting for a retransmit.
  bool realtime_plant = false;
  // Lease of a command that leaves MODE_DISABLED and does not ask for its own
  // (ctrl_command_t.lease_s = 0) [s]: without a renewal within it the controller
  // disarms by itself (docs/lcm-contract.md, "Lease").
  double lease_s = 2.0;
  // realtime_plant on a udpm bus: the real-time channels on a socket of the
  // loop's own, busy-polled ("udp"), or on liblcm ("lcm"; always so on memq://).
  std::string rt_transport = "udp";
  // Lockstep plant: sensors and actuation on a socket of the service's own
  // ("udp", on a udpm:// bus) or on liblcm ("lcm"); the plant must use the same
  // (plantsim run --lockstep-transport).
  std::string lockstep_transport = "lcm";
  // realtime_plant: what the real-time thread asks for (SCHED_FIFO, mlockall,
  // CPU affinity; all opt-in), reported in the summary.
  realtime::thread_request rt{};
  // realtime_plant on the UDP transport: how the real-time thread waits for
  // the next sensors. "block": in ppoll (on the plant's CPU at a priority above
  // it, the plant's send wakes it at once); "spin": sleep to 30 us before they
  // are due on the plant's schedule, then busy-poll (on a CPU of its own, where
  // a wake-up from idle costs tens of microseconds).
  std::string rt_poll = "block";
  // heartbeat_t.firmware_id (contract 4); empty: default_firmware_id(), with
  // "+defect-<name>" for a deliberately broken build (firmware.defect).
  std::string firmware_id;
};

// The name of the service's housekeeping thread (/proc/<pid>/task/*/comm).
inline constexpr const char* kHousekeepingThreadName = "ctrl-housekeep";

// The firmware id a service with these options announces.
std::string announced_firmware_id(const service_options& options);

struct service_summary {
  std::int64_t steps = 0;
  std::int64_t resent = 0;       // cached answers re-sent (plant retransmits)
  std::int64_t ahead = 0;        // sensors that arrived before the expected step
  std::int64_t commands = 0;     // ctrl_command_t received
  std::int64_t refused = 0;      // of which refused
  std::int64_t record_blocks = 0;
  std::int64_t record_blocks_dropped = 0;  // the queue to the housekeeping thread was full
  std::int64_t lease_lapses = 0;       // armed modes ended because their lease was not renewed
  std::int64_t rejected_messages = 0;  // malformed, foreign-fingerprint or (with a bus key) refused messages
  bool bus_key = false;                // commands are authenticated (--bus-key)
  bus::auth_refusals auth_refused{};   // commands the bus key refused, by kind (counted in rejected_messages too)
  std::string transport;               // of the real-time channels: "udp" or "lcm"
  realtime::thread_grant rt{};         // what the real-time thread asked for and got (realtime_plant only)
};

// The controller process: construct, then run(); or, for tests and benchmarks of
// the loop body, start_housekeeping(), loop_body() as often as wanted,
// stop_housekeeping(), summary().
class controller_service {
 public:
  // Opens the transports on options.lcm_url (bus::bus_error when refused).
  controller_service(const service_options& options, const std::atomic<bool>& stop);
  ~controller_service();  // stops the housekeeping thread
  controller_service(const controller_service&) = delete;
  controller_service& operator=(const controller_service&) = delete;

  // The whole run: the real-time thread's set-up (realtime_plant), housekeeping,
  // loop_body() until it returns false, the summary.
  service_summary run();

  void start_housekeeping();
  void stop_housekeeping();
  // One iteration of the real-time loop: the one bounded wait for sensors (at
  // most 5 ms; busy-polled on the UDP transport while the plant is stepping),
  // the steps it brought, commands latched and the lease checked at the step
  // boundary. False when the loop should end (stop, max_steps, idle_exit_s).
  // Real-time safe: no allocation, no lock.
  bool loop_body();
  service_summary summary() const;
  // The real-time channels travel on bus/udp_bus.hpp (else on liblcm).
  bool on_udp() const;

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

// Runs until `stop` becomes true, max_steps are done or the idle timeout expires.
service_summary run_service(const service_options& options, const std::atomic<bool>& stop);

}  // namespace relayrig::firmware
