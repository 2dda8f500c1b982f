// `plantsim run`: the plant process on the LCM bus, in lockstep with the
// controller or paced by the wall clock (docs/plantsim.md). Not real-time as a
// whole: the loop inside is (it waits in exactly one place per step, bounded).
#pragma once

#include <atomic>
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <string>

#include <nlohmann/json_fwd.hpp>

#include "plantsim/params.hpp"

namespace relayrig::plantsim {

/// What a realtime run must meet to count as valid. After a start-up allowance
/// every period is judged (overrun accounting in the style of Simulink
/// Real-Time): lateness of the period's start, its execution time, missed
/// deadlines, commands that were not there when the period began, and runs of
/// consecutive overruns (a period whose work ended after the next deadline).
struct realtime_contract {
  double allowance_s = 0.2;               // [s] periods of the first 0.2 s are not judged
  double lateness_p99_us_max = 20.0;      // [us]
  double missed_deadlines_pct_max = 0.1;  // [%] of judged periods
  double late_commands_pct_max = 1.0;     // [%] of judged periods
  int consecutive_overruns_max = 10;      // a longer run of overruns breaks the contract
  bool halt_on_overruns = false;          // end the run at once when that happens
};

struct run_options {
  plant_config config;
  std::string rig_id;
  bool realtime = false;
  std::string lcm_url;
  std::int64_t steps = -1;        // end after this many steps (-1: run until *stop)
  const std::atomic<bool>* stop = nullptr;  // raised by the executable's signal handler (never owned here)
  std::uint64_t seed = 1;         // run seed of the sensor noise
  int timeout_us = 20000;         // lockstep: wait before re-publishing
  int watchdog_timeouts = 25;     // lockstep: consecutive timeouts before the watchdog trips
  int rt_priority = 0;            // realtime: SCHED_FIFO priority (0 = do not ask)
  bool lock_memory = false;       // realtime: mlockall
  int rt_cpu = -1;                // realtime: pin the real-time thread to this CPU (-1 = do not ask)
  // realtime: the real-time channels on a socket of the loop's own ("udp", on a
  // udpm:// bus; docs/realtime.md) or on liblcm ("lcm", and always on memq://).
  std::string rt_transport = "udp";
  // lockstep: the sensors and actuation on a socket of the loop's own ("udp", on
  // a udpm:// bus: the round trip of bus/udp_bus.hpp, about half liblcm's) or on
  // liblcm ("lcm": where any LCM tool sees them). The controller must use the same.
  std::string lockstep_transport = "lcm";
  int spin_us = 50;               // realtime: spin this long before each deadline
  // realtime: the watchdog trips (inverter off, kFaultWatchdog latched) when no
  // answer was taken in for this long: a dead or silent controller.
  double rt_watchdog_s = 0.1;
  realtime_contract contract{};   // realtime: what the verdict judges
};

/// The plant process (docs/architecture.md, "Threads"): a real-time thread, the
/// caller's, that only steps the plant and exchanges sensors and actuation, and
/// a housekeeping thread that takes scenario commands in and publishes status,
/// heartbeat and ground truth. They meet in wait-free queues.
class plant_process {
 public:
  // Opens two LCM instances on o.lcm_url (bus::bus_error when LCM refuses it);
  // warnings at realtime setup go to spdlog.
  explicit plant_process(const run_options& o);
  ~plant_process();  // stops the housekeeping thread
  plant_process(const plant_process&) = delete;
  plant_process& operator=(const plant_process&) = delete;

  /// The whole run: housekeeping, the loop of o.realtime's mode until `steps`
  /// or *stop, the JSON summary on `out`. Returns the process exit code.
  int run(std::ostream& out);

  /// The lockstep loop a step at a time, for tests and benchmarks of its body:
  /// begin_lockstep() once, then lockstep_step() per step (real-time safe: no
  /// allocation, no lock, one bounded wait), end_lockstep() for the statistics.
  void start_housekeeping();
  void stop_housekeeping();
  void begin_lockstep();
  void lockstep_step();
  void end_lockstep();
  std::int64_t steps_done() const;

  /// The realtime loop a period at a time, likewise: begin_realtime() once
  /// (thread set-up, may log), then realtime_period() per period (real-time
  /// safe: sleeps to its absolute deadline, drains the socket, steps).
  void begin_realtime();
  void realtime_period();
  /// The plant's channels (sensors, actuation) travel on bus/udp_bus.hpp (else on liblcm).
  bool channels_on_udp() const;
  /// The JSON summary of the run so far (its "realtime" verdict in realtime mode).
  nlohmann::json summary() const;

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

/// Runs until `steps` are done or *stop; prints the JSON summary on `out`.
/// Returns the process exit code; throws bus::bus_error when LCM refuses o.lcm_url.
int run_plant(const run_options& o, std::ostream& out);

}  // namespace relayrig::plantsim
