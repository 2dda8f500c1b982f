// A wall-clock time as the dashboard writes it everywhere (tokens file, sessions,
// audit log): ISO 8601, UTC, to the second, "2025-01-31T12:00:00Z".
#pragma once

#include <chrono>
#include <string>

namespace relayrig::web {

std::string utc_text(std::chrono::system_clock::time_point t = std::chrono::system_clock::now());

}  // namespace relayrig::web
