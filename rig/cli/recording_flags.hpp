#pragma once
// The recording flags of rig tune and rig accept (rig/recording.hpp): one
// definition, so that a CI job writes them the same way for both.
#include <CLI/CLI.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>

#include <fmt/ranges.h>

#include "rig/recording.hpp"

namespace relayrig::rig::cli {

inline void add_recording_flags(CLI::App* cmd, recording_options& o) {
  cmd->add_option("--record-log", o.file,
                  "write the rigs' bus traffic (RIG.<id>.*, not the real-time SENSORS/ACTUATION) to this LCM log "
                  "(lcm-logplayer, lcm-spy, rig analyze)");
  cmd->add_option("--record-log-dir", o.directory,
                  "or: a new LCM log per run in this directory (rig-<command>-<UTC>-<pid>.lcmlog)");
  cmd->add_option("--record-log-keep", o.keep, "with --record-log-dir: keep the newest N logs there")
      ->capture_default_str();
  cmd->add_option("--record-log-max-mb", o.max_mb, "stop recording when the log reaches this size [MiB]")
      ->capture_default_str();
}

// A run's recording, started once its rigs are known and finished before its report.
class run_recording {
 public:
  // Throws std::invalid_argument naming the flag (exit 2 for the caller).
  run_recording(const recording_options& o, const std::string& command, const std::string& lcm_url,
                const std::vector<std::string>& rig_ids) {
    if (!o.enabled()) return;
    const std::string path = recording_path(o, command);
    recording_ = std::make_unique<bus_recording>(lcm_url, rig_ids, path, o.max_mb);
    spdlog::info("recording the bus traffic of rig{} {} to '{}'", rig_ids.size() == 1 ? "" : "s",
                 fmt::format("{}", fmt::join(rig_ids, ", ")), path);
  }
  // The recording's summary (null without one).
  nlohmann::json finish() {
    if (!recording_) return nullptr;
    const recording_summary s = recording_->finish();
    spdlog::info("recorded {} messages ({} bytes) to '{}'{}{}", s.messages, s.bytes, s.file,
                 s.capped ? "; stopped at the cap" : "",
                 s.dropped ? fmt::format("; {} dropped (the writer fell behind)", s.dropped) : "");
    return s.to_json();
  }

 private:
  std::unique_ptr<bus_recording> recording_;
};

}  // namespace relayrig::rig::cli
