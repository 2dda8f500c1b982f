#pragma once
// Field readers for the JSON forms of the contract (scenarios and their faults,
// bus/scenario_json.hpp) and of the files built on it (rig accept's suites,
// rig/accept/suite.hpp): each names the field by its path in the document and
// refuses with "<path>: expected <what>, got <value>" (scenario_json_error).
// Not real-time.
#include <cstdint>
#include <initializer_list>
#include <string>

#include <nlohmann/json_fwd.hpp>

#include "bus/scenario_json.hpp"

namespace relayrig::bus::json_fields {

// Throws scenario_json_error "<field>: expected <expected>, got <got as JSON>".
[[noreturn]] void refuse(const std::string& field, const std::string& expected, const nlohmann::json& got);
// `j` is an object with no key beyond `keys` ("<path>.<key>: unknown field (expected one of ...)").
void only_keys(const nlohmann::json& j, const std::string& path, std::initializer_list<const char*> keys);
double finite_number(const nlohmann::json& j, const std::string& field);
bool boolean(const nlohmann::json& j, const std::string& field);
std::int64_t integer(const nlohmann::json& j, const std::string& field, std::int64_t lo, std::int64_t hi);

}  // namespace relayrig::bus::json_fields
