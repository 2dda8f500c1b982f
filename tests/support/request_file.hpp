#pragma once
// A campaign request written where a test's `rig tune --request F` reads it:
// the test's temporary directory, one file per name and process.
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

namespace relayrig::testing {

inline std::string write_request(const std::string& name, const nlohmann::json& j) {
  const std::string path = ::testing::TempDir() + name + "-" + std::to_string(getpid()) + ".json";
  std::ofstream(path) << j.dump();
  return path;
}

}  // namespace relayrig::testing
