#include "plantsim/presets.hpp"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace relayrig::plantsim {
namespace {

namespace fs = std::filesystem;

nlohmann::json read_json_file(const fs::path& path, const std::string& label) {
  std::ifstream in(path);
  if (!in) throw preset_error(label + ": cannot open the file (expected a readable JSON preset)");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {  // parse errors, and 1e999 (number overflow)
    throw preset_error(label + ": expected valid JSON: " + e.what());
  }
}

}  // namespace

std::string preset_directory() {
  std::array<char, 4096> buf{};
  const ssize_t n = ::readlink("/proc/self/exe", buf.data(), buf.size() - 1);
  if (n > 0) {
    const fs::path exe(std::string(buf.data(), static_cast<std::size_t>(n)));
    const fs::path beside = exe.parent_path().parent_path() / "share" / "relayrig" / "presets";
    std::error_code ec;
    if (fs::is_directory(beside, ec)) return beside.string();
  }
#ifdef RELAYRIG_PLANTSIM_SOURCE_PRESET_DIR
  std::error_code ec;
  if (fs::is_directory(RELAYRIG_PLANTSIM_SOURCE_PRESET_DIR, ec)) return RELAYRIG_PLANTSIM_SOURCE_PRESET_DIR;
#endif
  throw preset_error("presets: no preset directory found beside the executable or in the source tree");
}

std::vector<std::string> preset_names() {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(preset_directory()))
    if (e.path().extension() == ".json") names.push_back(e.path().stem().string());
  std::sort(names.begin(), names.end());
  return names;
}

nlohmann::ordered_json preset_json_in_file_order(const std::string& name) {
  (void)preset_json(name);  // the same checks and errors
  std::ifstream in(fs::path(preset_directory()) / (name + ".json"));
  return nlohmann::ordered_json::parse(in);
}

nlohmann::json preset_json(const std::string& name) {
  const auto names = preset_names();
  if (std::find(names.begin(), names.end(), name) == names.end()) {
    std::ostringstream os;
    os << "--preset: expected one of";
    for (const auto& n : names) os << ' ' << n;
    os << ", got \"" << name << "\"";
    throw preset_error(os.str());
  }
  return read_json_file(fs::path(preset_directory()) / (name + ".json"), "preset " + name);
}

plant_config load_preset(const std::string& name) { return parse_preset(preset_json(name), name); }

plant_config load_preset_file(const std::string& path) {
  const nlohmann::json j = read_json_file(path, "--preset-file: " + path);
  try {
    return parse_preset(j, fs::path(path).filename().string());
  } catch (const preset_error& e) {
    throw preset_error(std::string("--preset-file: ") + e.what());
  }
}

}  // namespace relayrig::plantsim
