// rig ctrl: the emulated DSP firmware on the bus, as a user starts it. The
// service itself lives beside the firmware (firmware/service.hpp); this is only
// its command line.
#include <fmt/core.h>

#include "bus/contract.hpp"
#include "cli/bus_key_flag.hpp"
#include "cli/entry.hpp"
#include "firmware/service.hpp"
#include "realtime/thread_setup.hpp"
#include "rig/cli/commands.hpp"

namespace relayrig::rig::cli {

void add_ctrl_command(CLI::App& app, const std::atomic<bool>& stop) {
  auto ctrl = std::make_shared<firmware::service_options>();
  ctrl->lcm_url = bus::kDefaultLcmUrl;
  auto* cmd = app.add_subcommand("ctrl", "Run the emulated DSP firmware (controller under test) on the bus");
  cmd->add_option("--rig-id", ctrl->rig_id, "rig id (channels RIG.<id>.*)")->required();
  cmd->add_option("--lcm-url", ctrl->lcm_url, "LCM provider URL")->capture_default_str();
  auto bus_key = std::make_shared<std::string>();
  relayrig::cli::add_bus_key_flag(cmd, *bus_key);
  cmd->add_option("--pole-pairs", ctrl->firmware.pole_pairs, "pole pairs the firmware is built for")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  cmd->add_option("--ts", ctrl->firmware.current_sample_time_s, "current-loop sample time [s]")
      ->check(CLI::Range(1e-6, 1.0))
      ->capture_default_str();
  cmd->add_option("--speed-divider", ctrl->firmware.speed_loop_divider, "current periods per speed period")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  cmd->add_option("--max-steps", ctrl->max_steps, "stop after this many steps (0 = run until stopped)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--idle-exit", ctrl->idle_exit_s, "stop after this long without sensors once stepping [s]")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--lease-s", ctrl->lease_s,
                  "lease of an armed mode without its own lease_s: disarm unless renewed within it [s]")
      ->check(CLI::Range(0.05, 60.0))
      ->capture_default_str();
  cmd->add_flag("--realtime", ctrl->realtime_plant,
                "the plant is paced by the wall clock: answer the newest sensors, skip lost steps");
  cmd->add_option("--rt-transport", ctrl->rt_transport,
                  "realtime: sensors and actuation on a busy-polled socket of its own (udp, on a udpm bus) or liblcm")
      ->check(CLI::IsMember({"udp", "lcm"}))
      ->capture_default_str();
  cmd->add_option("--lockstep-transport", ctrl->lockstep_transport,
                  "lockstep: sensors and actuation on a socket of its own (udp, on a udpm bus; the plant must use the "
                  "same) or liblcm")
      ->check(CLI::IsMember({"udp", "lcm"}))
      ->capture_default_str();
  ctrl->rt.fifo_priority = realtime::kControllerFifoPriority;
  ctrl->rt.cpu = realtime::default_realtime_cpu();
  cmd->add_option("--rt-priority", ctrl->rt.fifo_priority,
                  "realtime: ask for SCHED_FIFO at this priority (0 = do not; SCHED_OTHER where refused)")
      ->check(CLI::Range(0, 99))
      ->capture_default_str();
  cmd->add_option("--rt-cpu", ctrl->rt.cpu,
                  "realtime: pin the real-time thread to this CPU (-1 = do not; default the last CPU, the plant's too)")
      ->check(CLI::Range(-1, 1023))
      ->capture_default_str();
  cmd->add_option("--rt-poll", ctrl->rt_poll,
                  "realtime: wait for the sensors on the socket (block: on the plant's CPU, its send wakes this "
                  "thread at once) or busy-poll from 30 us before they are due (spin: on a CPU of its own)")
      ->check(CLI::IsMember({"block", "spin"}))
      ->capture_default_str();
  cmd->add_flag("--mlockall", ctrl->rt.lock_memory, "realtime: lock the process's memory");
  cmd->add_option("--firmware-id", ctrl->firmware_id,
                  "firmware id the heartbeat announces (default: the build's, " + firmware::default_firmware_id() + ")");
  auto defect = std::make_shared<std::string>("none");
  cmd->add_option("--defect", *defect,
                  "run a deliberately broken firmware (none, current-sensor-sign, no-anti-windup) to show that an "
                  "acceptance suite fails it")
      ->capture_default_str();
  cmd->callback([ctrl, defect, bus_key, &stop] {
    if (!bus::valid_rig_id(ctrl->rig_id))
      throw relayrig::cli::usage_error("--rig-id", bus::rig_id_expectation(ctrl->rig_id));
    relayrig::cli::use_bus_key_flag(*bus_key);
    try {
      ctrl->firmware.defect = firmware::firmware_defect_of(*defect);
    } catch (const std::invalid_argument& e) {
      throw relayrig::cli::usage_error("--defect", e.what());
    }
    if (ctrl->firmware_id.size() > 64 || ctrl->firmware_id.find_first_of("\n\r\t") != std::string::npos)
      throw relayrig::cli::usage_error("--firmware-id", "expected at most 64 printable characters, got '" +
                                                            ctrl->firmware_id + "'");
    const auto s = firmware::run_service(*ctrl, stop);
    // What the real-time thread asked for and got (all false unless --realtime asked).
    auto grant = [](const realtime::grant& g) {
      return fmt::format("{{\"asked\":{},\"granted\":{}}}", g.asked, g.granted);
    };
    fmt::print(
        "{{\"steps\":{},\"resent\":{},\"ahead\":{},\"commands\":{},\"refused\":{},\"record_blocks\":{},\"record_blocks_dropped\":{},"
        "\"rejected_messages\":{},\"bus_auth\":{{\"key\":{},\"refused\":{}}},\"lease_lapses\":{},\"transport\":\"{}\",\"realtime_setup\":{{\"sched_fifo\":{},"
        "\"mlockall\":{},\"cpu_affinity\":{},\"poll\":\"{}\"}}}}\n",
        s.steps, s.resent, s.ahead, s.commands, s.refused, s.record_blocks, s.record_blocks_dropped, s.rejected_messages,
        s.bus_key, bus::auth_refusals_json(s.auth_refused), s.lease_lapses,
        s.transport, grant(s.rt.fifo), grant(s.rt.memory), grant(s.rt.affinity), ctrl->rt_poll);
  });
}

}  // namespace relayrig::rig::cli
