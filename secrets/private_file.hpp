#pragma once
// A file that holds a secret (the bus key, the dashboard's token hashes): read
// only when nobody but its owner may read or write it, and its owner is this
// process's user or root (as ssh takes a key). The checks are made on the open
// descriptor, so the file read is the file checked. Not real-time.
#include <stdexcept>
#include <string>

namespace relayrig::secrets {

// Why a private file cannot serve; what() is the reason alone (the caller names
// the file and its flag): "cannot read it (No such file or directory)",
// "expected a regular file", "readable or writable by group or others (mode
// 0644): expected mode 0600 (chmod 600 'rig.key')", "owned by uid 1000:
// expected a file of this user (uid 0) or of root".
struct private_file_error : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

inline constexpr long kMaxPrivateFileBytes = 1 << 20;

// The whole text of the file at `path` (at most kMaxPrivateFileBytes); throws private_file_error.
std::string read_private_file(const std::string& path);

}  // namespace relayrig::secrets
