#include "rig/recording.hpp"

#include <lcm/eventlog.h>
#include <lcm/lcm.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <stdexcept>

#include <fmt/core.h>
#include <spdlog/spdlog.h>

#include "bus/dispatch.hpp"
#include "bus/lcm_bus.hpp"

namespace relayrig::rig {
namespace {

namespace fs = std::filesystem;

constexpr const char* kLogPrefix = "rig-";
constexpr const char* kLogSuffix = ".lcmlog";

// An event's size in the file: the sync word, the event number, the time stamp,
// the two lengths, then the channel and the data (lcm-logger's format).
std::int64_t event_file_bytes(std::size_t channel, std::size_t data) {
  return 4 + 8 + 8 + 4 + 4 + static_cast<std::int64_t>(channel + data);
}

// "20261222T021411.123456Z": sortable, unique to the microsecond.
std::string utc_stamp() {
  const auto now = std::chrono::system_clock::now();
  const auto us = std::chrono::duration_cast<std::chrono::microseconds>(now.time_since_epoch()).count();
  const std::time_t t = static_cast<std::time_t>(us / 1000000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[40];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%S", &tm);
  return fmt::format("{}.{:06d}Z", buf, static_cast<int>(us % 1000000));
}

bool is_our_log(const fs::path& p) {
  const std::string name = p.filename().string();
  return name.size() > std::strlen(kLogPrefix) + std::strlen(kLogSuffix) && name.rfind(kLogPrefix, 0) == 0 &&
         name.compare(name.size() - std::strlen(kLogSuffix), std::strlen(kLogSuffix), kLogSuffix) == 0;
}

}  // namespace

void recording_options::check() const {
  if (!file.empty() && !directory.empty())
    throw std::invalid_argument("--record-log: expected either --record-log FILE or --record-log-dir DIR, got both");
  if (!std::isfinite(max_mb) || !(max_mb > 0.0) || max_mb > 1e6)
    throw std::invalid_argument("--record-log-max-mb: expected a size in (0, 1e6] MiB, got " + fmt::format("{}", max_mb));
  if (keep < 1 || keep > 100000)
    throw std::invalid_argument("--record-log-keep: expected a count of logs in [1, 100000], got " + std::to_string(keep));
}

std::string recording_path(const recording_options& o, const std::string& command) {
  if (!o.file.empty()) return o.file;
  const fs::path dir(o.directory);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    throw std::invalid_argument("--record-log-dir: cannot make or use the directory '" + o.directory +
                                "': " + (ec ? ec.message() : std::string("not a directory")));
  // Retention: the newest keep - 1 of the logs already there stay beside the new one.
  std::vector<std::pair<fs::file_time_type, fs::path>> logs;
  for (const auto& entry : fs::directory_iterator(dir, ec))
    if (entry.is_regular_file() && is_our_log(entry.path())) logs.emplace_back(entry.last_write_time(), entry.path());
  if (ec) throw std::invalid_argument("--record-log-dir: cannot read '" + o.directory + "': " + ec.message());
  std::sort(logs.begin(), logs.end());  // oldest first (names order those written in the same tick)
  const std::size_t keep_old = static_cast<std::size_t>(o.keep - 1);
  for (std::size_t i = 0; i + keep_old < logs.size(); ++i) {
    fs::remove(logs[i].second, ec);
    if (ec) spdlog::warn("--record-log-keep: could not remove the old log '{}': {}", logs[i].second.string(), ec.message());
    else spdlog::info("--record-log-keep {}: removed the old log '{}'", o.keep, logs[i].second.string());
  }
  const std::string name = std::string(kLogPrefix) + command + "-" + utc_stamp() + "-" + std::to_string(::getpid()) + kLogSuffix;
  return (dir / name).string();
}

nlohmann::json recording_summary::to_json() const {
  nlohmann::json j{{"file", file},         {"messages", messages}, {"bytes", bytes},
                   {"dropped", dropped},   {"capped", capped},     {"max_mb", max_mb}};
  if (capped)
    j["note"] = fmt::format("the recording stopped at its cap of {} MiB; {} later messages are not in the log", max_mb,
                            not_recorded);
  return j;
}

bus_recording::bus_recording(const std::string& lcm_url, const std::vector<std::string>& rig_ids,
                             const std::string& path, double max_mb)
    : path_(path), max_bytes_(static_cast<std::int64_t>(max_mb * 1024.0 * 1024.0)) {
  summary_.file = path;
  summary_.max_mb = max_mb;
  log_ = lcm_eventlog_create(path.c_str(), "w");
  if (!log_)
    throw std::invalid_argument("--record-log: cannot write '" + path + "': " + std::strerror(errno));
  lcm_ = lcm_create(lcm_url.c_str());
  if (!lcm_) {
    lcm_eventlog_destroy(log_);
    throw bus::bus_error("--lcm-url: LCM could not open '" + lcm_url + "' for the recording");
  }
  // RIG\.(a|b)\..*: the rigs' channels on the bus's port (LCM anchors the expression).
  std::string ids;
  for (const auto& id : rig_ids) ids += (ids.empty() ? "" : "|") + bus::regex_quote(id);
  const std::string regex = "RIG\\.(" + ids + ")\\..*";
  auto on_message = [](const lcm_recv_buf_t* rbuf, const char* channel, void* self) {
    static_cast<bus_recording*>(self)->received(channel, rbuf->data, rbuf->data_size, rbuf->recv_utime);
  };
  lcm_subscription_t* sub = lcm_subscribe(lcm_, regex.c_str(), on_message, this);
  if (!sub) {
    lcm_destroy(lcm_);
    lcm_eventlog_destroy(log_);
    throw bus::bus_error("--record-log: LCM refused the subscription '" + regex + "'");
  }
  // The listener hands each message on at once; LCM's own queue only bridges a descheduled listener.
  lcm_subscription_set_queue_capacity(sub, 4096);
  writer_ = std::thread([this] { write(); });
  listener_ = std::thread([this] { listen(); });
}

bus_recording::~bus_recording() { finish(); }

void bus_recording::received(const char* channel, const void* data, std::uint32_t size, std::int64_t utime) {
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  std::lock_guard lock(mutex_);
  const std::int64_t need = event_file_bytes(std::strlen(channel), size);
  if (queued_bytes_ + need > kQueueBytes) {
    ++summary_.dropped;
    return;
  }
  queue_.push_back({utime, channel, std::vector<std::uint8_t>(bytes, bytes + size)});
  queued_bytes_ += need;
  wake_.notify_one();
}

void bus_recording::listen() {
  while (!listen_stop_.load()) lcm_handle_timeout(lcm_, 20);
  // The tail: the run's last messages still in flight.
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(kTailMs);
  while (std::chrono::steady_clock::now() < until) lcm_handle_timeout(lcm_, 10);
  std::lock_guard lock(mutex_);
  writer_done_ = true;
  wake_.notify_one();
}

void bus_recording::write() {
  std::int64_t written_bytes = 0;
  for (;;) {
    event e;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return !queue_.empty() || writer_done_; });
      if (queue_.empty()) break;  // done, and nothing left
      e = std::move(queue_.front());
      queue_.pop_front();
      queued_bytes_ -= event_file_bytes(e.channel.size(), e.data.size());
    }
    const std::int64_t need = event_file_bytes(e.channel.size(), e.data.size());
    if (summary_.capped || written_bytes + need > max_bytes_) {
      if (!summary_.capped)
        spdlog::warn("--record-log-max-mb: '{}' reached its cap of {} MiB after {} messages; recording stopped "
                     "(the run goes on)", path_, summary_.max_mb, summary_.messages);
      summary_.capped = true;
      ++summary_.not_recorded;
      continue;
    }
    lcm_eventlog_event_t le{};
    le.eventnum = summary_.messages;
    le.timestamp = e.utime;
    le.channellen = static_cast<std::int32_t>(e.channel.size());
    le.datalen = static_cast<std::int32_t>(e.data.size());
    le.channel = e.channel.data();
    le.data = e.data.data();
    if (lcm_eventlog_write_event(log_, &le) != 0) {
      spdlog::error("--record-log: cannot write '{}': {}; recording stopped", path_, std::strerror(errno));
      summary_.capped = true;  // nothing more can be written
      continue;
    }
    written_bytes += need;
    ++summary_.messages;
  }
  summary_.bytes = written_bytes;
}

recording_summary bus_recording::finish() {
  if (finished_) return summary_;
  finished_ = true;
  listen_stop_.store(true);
  if (listener_.joinable()) listener_.join();
  if (writer_.joinable()) writer_.join();
  lcm_destroy(lcm_);
  lcm_eventlog_destroy(log_);  // flushes and closes
  lcm_ = nullptr;
  log_ = nullptr;
  std::lock_guard lock(mutex_);
  return summary_;
}

}  // namespace relayrig::rig
