#include "bus/contract.hpp"

#include <algorithm>
#include <charconv>
#include <stdexcept>
#include <string>

namespace relayrig::bus {

bool valid_rig_id(std::string_view id) {
  if (id.empty() || id.size() > 32) return false;
  for (char c : id) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::string any_rig_channel(std::string_view name) { return "RIG\\.[A-Za-z0-9_-]+\\." + std::string(name); }

std::string realtime_channels_url(const std::string& url) {
  constexpr std::string_view scheme = "udpm://";
  if (url.rfind(scheme, 0) != 0) return url;
  const std::size_t query = std::min(url.find('?'), url.size());
  const std::string address = url.substr(scheme.size(), query - scheme.size());
  const std::size_t colon = address.find(':');
  std::string host = address, port_text = "7667";
  if (colon != std::string::npos) host = address.substr(0, colon), port_text = address.substr(colon + 1);
  int port = 0;
  const auto [end, ec] = std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
  if (ec != std::errc{} || end != port_text.data() + port_text.size() || port < 1 || port > 65535 - kRealtimePortOffset)
    throw std::invalid_argument("--lcm-url: expected a udpm port in 1-" + std::to_string(65535 - kRealtimePortOffset) +
                                ", got '" + url + "'");
  if (host.empty()) host = "239.255.76.67";
  return std::string(scheme) + host + ":" + std::to_string(port + kRealtimePortOffset) + url.substr(query);
}

std::string channel(std::string_view rig_id, std::string_view name) {
  if (!valid_rig_id(rig_id))
    throw std::invalid_argument("rig id: " + rig_id_expectation(rig_id));
  std::string c = "RIG.";
  c.append(rig_id).append(".").append(name);
  return c;
}

std::string_view rig_id_of_channel(std::string_view c) {
  constexpr std::string_view prefix = "RIG.";
  if (c.substr(0, prefix.size()) != prefix) return {};
  const auto rest = c.substr(prefix.size());
  const auto dot = rest.find('.');
  if (dot == std::string_view::npos || dot == 0) return {};
  return rest.substr(0, dot);
}

}  // namespace relayrig::bus
