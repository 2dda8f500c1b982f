// Finding and loading presets. Presets ship in plantsim/presets/ and are copied
// next to the executable at build time (build/share/relayrig/presets), so that
// `build/bin/plantsim preset NAME` works from any directory. Not real-time.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "plantsim/params.hpp"

namespace relayrig::plantsim {

/// Directory holding the shipped presets: <exe dir>/../share/relayrig/presets if
/// present, else the source tree's plantsim/presets (compiled in). Throws
/// preset_error if neither exists.
std::string preset_directory();

/// Names of the shipped presets (file names without .json), sorted.
std::vector<std::string> preset_names();

/// The shipped preset's JSON; throws preset_error naming the unknown preset and
/// listing the known ones.
nlohmann::json preset_json(const std::string& name);

/// The same, keeping the file's key order (for printing).
nlohmann::ordered_json preset_json_in_file_order(const std::string& name);

/// Loads and validates a shipped preset or a user's preset file. Errors name
/// the file, the field, the value and what was expected.
plant_config load_preset(const std::string& name);
plant_config load_preset_file(const std::string& path);

}  // namespace relayrig::plantsim
