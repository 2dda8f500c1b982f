#pragma once
// Recordings a CI job keeps (docs/accept.md, "Recordings"): a standard LCM log
// (the lcm-logger format that lcm::LogFile reads and writes: lcm-logplayer
// replays it, lcm-spy reads it) of one run's rig traffic on the bus, every
// channel RIG.<id>.* of its rigs on the bus's port. The real-time channels
// (SENSORS, ACTUATION and their scalar forms) travel on port + 1 and are not in
// it (bus/contract.hpp, kRealtimePortOffset); what a campaign's analysis needs
// is (CTRL_CMD, CTRL_ACK, RECORD, GROUND_TRUTH, PLANT_STATUS, SCENARIO, EVENTS,
// HEARTBEAT, TELEMETRY).
//
// The recording never stalls the run it records: it listens on its own LCM
// instance in its own thread, which only copies each message into a bounded
// queue (dropped, and counted, if the writer falls behind by kQueueBytes); a
// second thread writes the file. A size cap stops the recording (said once on
// the log, and in the summary) while the run goes on.
#include <nlohmann/json.hpp>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

struct _lcm_t;
struct _lcm_eventlog_t;

namespace relayrig::rig {

// Where a run's recording goes (rig tune / rig accept --record-log*).
struct recording_options {
  std::string file;        // --record-log FILE
  std::string directory;   // --record-log-dir DIR: a new log there per run, named rig-<command>-<UTC>-<pid>.lcmlog
  int keep = 20;           // --record-log-keep N: the newest N logs of DIR kept (older rig-*.lcmlog removed)
  double max_mb = 512.0;   // --record-log-max-mb: the cap [MiB]; recording stops there
  bool enabled() const { return !file.empty() || !directory.empty(); }
  // Throws std::invalid_argument "<flag>: expected ..., got ...".
  void check() const;
};

// The file a run of `command` ("tune", "accept") records to: options.file, or
// a new name in options.directory (created if missing), whose older logs beyond
// the newest keep - 1 are removed first. Throws std::invalid_argument naming
// the flag and the path when the directory cannot be made or read.
std::string recording_path(const recording_options& options, const std::string& command);

// What a recording kept.
struct recording_summary {
  std::string file;
  std::int64_t messages = 0;      // written to the file
  std::int64_t bytes = 0;         // the file's size
  std::int64_t dropped = 0;       // received but not written: the writer fell behind
  bool capped = false;            // the cap was reached: the recording stopped there
  std::int64_t not_recorded = 0;  // messages after the cap
  double max_mb = 0.0;
  nlohmann::json to_json() const;
};

class bus_recording {
 public:
  // Bounds the queue between the listener and the writer [bytes].
  static constexpr std::int64_t kQueueBytes = 64ll << 20;

  // Starts recording the channels RIG.<id>.* of `rig_ids` at `lcm_url` into
  // `path` (created or truncated). Listening has begun when it returns.
  // Throws std::invalid_argument "--record-log: cannot write '<path>': ..."
  // for a file it cannot create, bus::bus_error for a URL LCM refuses.
  bus_recording(const std::string& lcm_url, const std::vector<std::string>& rig_ids, const std::string& path,
                double max_mb);
  ~bus_recording();
  bus_recording(const bus_recording&) = delete;
  bus_recording& operator=(const bus_recording&) = delete;

  // Listens a little longer (kTailMs, for the run's last messages still in
  // flight), writes what is queued and closes the file. Idempotent.
  recording_summary finish();
  static constexpr int kTailMs = 150;

 private:
  struct event {
    std::int64_t utime;
    std::string channel;
    std::vector<std::uint8_t> data;
  };
  void listen();
  void write();
  void received(const char* channel, const void* data, std::uint32_t size, std::int64_t utime);

  std::string path_;
  std::int64_t max_bytes_;
  _lcm_t* lcm_ = nullptr;
  _lcm_eventlog_t* log_ = nullptr;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<event> queue_;
  std::int64_t queued_bytes_ = 0;
  bool writer_done_ = false;  // under mutex_: the listener ended, write what is left and stop
  std::atomic<bool> listen_stop_{false};
  recording_summary summary_;
  bool finished_ = false;
  std::thread listener_, writer_;
};

}  // namespace relayrig::rig
