#include "bus/contract.hpp"

#include <stdexcept>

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
