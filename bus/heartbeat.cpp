#include "bus/heartbeat.hpp"

#include <unistd.h>

#include "bus/contract.hpp"
#include "realtime/clock.hpp"

namespace relayrig::bus {
namespace {
std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}
}  // namespace

heartbeat_publisher::heartbeat_publisher(lcm_bus& bus, std::string rig_id, std::string role,
                                         std::chrono::milliseconds period)
    : bus_(bus), channel_(channel(rig_id, channel_name::kHeartbeat)), period_(period) {
  msg_.rig_id = std::move(rig_id);
  msg_.role = std::move(role);
  msg_.contract_version = kContractVersion;
  msg_.pid = static_cast<std::int32_t>(getpid());
  msg_.host = host_name();
}

void heartbeat_publisher::poll(const std::string& state) {
  const auto now = std::chrono::steady_clock::now();
  if (sent_ && now - last_ < period_) return;
  publish(state);
}

void heartbeat_publisher::publish(const std::string& state) {
  last_ = std::chrono::steady_clock::now();
  sent_ = true;
  msg_.utime = realtime::wall_utime();
  msg_.state = state;
  bus_.publish(channel_, msg_);
}

heartbeat_monitor::heartbeat_monitor(lcm_bus& bus) {
  bus.subscribe_matching<heartbeat_t>(bus::any_rig_channel(bus::channel_name::kHeartbeat),
                                      [this](const heartbeat_t& hb, const message_info& info) { on_heartbeat(hb, info); });
}

void heartbeat_monitor::on_heartbeat(const heartbeat_t& hb, const message_info& info) {
  const std::string key = hb.rig_id + "/" + hb.role + "/" + hb.host + "/" + std::to_string(hb.pid);
  auto [it, inserted] = peers_.try_emplace(key);
  peer_info& p = it->second;
  p.rig_id = hb.rig_id;
  p.role = hb.role;
  p.pid = hb.pid;
  p.host = hb.host;
  p.state = hb.state;
  p.firmware_id = hb.firmware_id;
  p.last_seen_utime = info.recv_utime;
  ++p.heartbeats;
  const bool version_ok = hb.contract_version == kContractVersion;
  if (inserted || p.contract_version != hb.contract_version) {
    if (!version_ok)
      problems_.push_back("heartbeat from " + key + ": contract_version " + std::to_string(hb.contract_version) +
                          " is unknown (this build speaks " + std::to_string(kContractVersion) + ")");
  }
  p.contract_version = hb.contract_version;
  const bool id_ok = rig_id_of_channel(info.channel) == hb.rig_id;
  if (!id_ok && inserted)
    problems_.push_back(std::string("heartbeat on ") + info.channel + ": rig_id '" + hb.rig_id +
                        "' disagrees with the channel");
  p.compatible = version_ok && id_ok;
}

}  // namespace relayrig::bus
