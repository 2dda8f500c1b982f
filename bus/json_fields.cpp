#include "bus/json_fields.hpp"

#include <cmath>

#include <nlohmann/json.hpp>

namespace relayrig::bus::json_fields {

using json = nlohmann::json;

void refuse(const std::string& field, const std::string& expected, const json& got) {
  throw scenario_json_error(field + ": expected " + expected + ", got " + got.dump());
}

void only_keys(const json& j, const std::string& path, std::initializer_list<const char*> keys) {
  if (!j.is_object()) refuse(path, "an object", j);
  for (const auto& [key, value] : j.items()) {
    bool known = false;
    for (const char* k : keys) known |= key == k;
    if (!known) {
      std::string list;
      for (const char* k : keys) list += (list.empty() ? "" : ", ") + std::string(k);
      throw scenario_json_error(path + "." + key + ": unknown field (expected one of " + list + ")");
    }
  }
}

double finite_number(const json& j, const std::string& field) {
  if (!j.is_number()) refuse(field, "a number", j);
  const double v = j.get<double>();
  if (!std::isfinite(v)) refuse(field, "a finite number", j);
  return v;
}

bool boolean(const json& j, const std::string& field) {
  if (!j.is_boolean()) refuse(field, "true or false", j);
  return j.get<bool>();
}

std::int64_t integer(const json& j, const std::string& field, std::int64_t lo, std::int64_t hi) {
  if (!j.is_number_integer()) refuse(field, "an integer", j);
  const auto v = j.get<std::int64_t>();
  if (v < lo || v > hi) refuse(field, "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", j);
  return v;
}

}  // namespace relayrig::bus::json_fields
