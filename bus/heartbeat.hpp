#pragma once
// Discovery: every process publishes a heartbeat_t once a second on
// RIG.<id>.HEARTBEAT; a monitor lists who is on the bus and flags peers that
// speak another contract version. Not real-time: call from a non-RT thread or
// between steps at a low rate.
#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "bus/lcm_bus.hpp"
#include "relayrig/heartbeat_t.hpp"

namespace relayrig::bus {

class heartbeat_publisher {
 public:
  heartbeat_publisher(lcm_bus& bus, std::string rig_id, std::string role,
                      std::chrono::milliseconds period = std::chrono::milliseconds(1000));
  // Publishes if a period has passed since the last heartbeat (and at the first call).
  void poll(const std::string& state);
  // Publishes now.
  void publish(const std::string& state);
  // heartbeat_t.firmware_id from now on (role "ctrl": the firmware's version or build hash).
  void set_firmware_id(std::string firmware_id) { msg_.firmware_id = std::move(firmware_id); }

 private:
  lcm_bus& bus_;
  std::string channel_;
  heartbeat_t msg_{};
  std::chrono::milliseconds period_;
  std::chrono::steady_clock::time_point last_{};
  bool sent_ = false;
};

struct peer_info {
  std::string rig_id;
  std::string role;
  std::int32_t contract_version = 0;
  bool compatible = false;   // contract_version == kContractVersion
  std::int32_t pid = 0;
  std::string host;
  std::string state;
  std::string firmware_id;           // heartbeat_t.firmware_id ("" for roles without firmware)
  std::int64_t last_seen_utime = 0;  // [us] receive time of the last heartbeat
  std::int64_t heartbeats = 0;
};

class heartbeat_monitor {
 public:
  // Subscribes to the heartbeats of every rig on `bus`. A heartbeat whose rig_id
  // disagrees with its channel, or with an unknown contract version, is
  // reported through incompatible() (and in the peer's `compatible` flag).
  explicit heartbeat_monitor(lcm_bus& bus);
  // Peers keyed by "<rig_id>/<role>/<host>/<pid>".
  const std::map<std::string, peer_info>& peers() const { return peers_; }
  // Human-readable problems seen so far (version mismatch, inconsistent ids).
  const std::vector<std::string>& problems() const { return problems_; }

 private:
  void on_heartbeat(const heartbeat_t& hb, const message_info& info);
  std::map<std::string, peer_info> peers_;
  std::vector<std::string> problems_;
};

}  // namespace relayrig::bus
