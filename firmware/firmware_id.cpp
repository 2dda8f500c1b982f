#include "firmware/firmware_id.hpp"

#include <stdexcept>

#ifndef RELAYRIG_BUILD_ID
#define RELAYRIG_BUILD_ID "unknown"
#endif

namespace relayrig::firmware {

std::string default_firmware_id() { return std::string("relayrig-") + RELAYRIG_BUILD_ID; }

namespace {
struct named_defect {
  firmware_defect defect;
  const char* name;
};
constexpr named_defect kDefects[] = {{firmware_defect::none, "none"},
                                     {firmware_defect::current_sensor_sign, "current-sensor-sign"},
                                     {firmware_defect::no_anti_windup, "no-anti-windup"}};
}  // namespace

std::vector<std::string> firmware_defect_names() {
  std::vector<std::string> names;
  for (const auto& d : kDefects) names.emplace_back(d.name);
  return names;
}

firmware_defect firmware_defect_of(std::string_view name) {
  std::string known;
  for (const auto& d : kDefects) {
    if (name == d.name) return d.defect;
    known += (known.empty() ? "" : ", ") + std::string(d.name);
  }
  throw std::invalid_argument("expected one of " + known + ", got '" + std::string(name) + "'");
}

std::string firmware_defect_name(firmware_defect defect) {
  for (const auto& d : kDefects)
    if (d.defect == defect) return d.name;
  return "none";
}

}  // namespace relayrig::firmware
