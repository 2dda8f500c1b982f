// Parsing of an HTTP request target ("/api/runs?rig_id=a%20b") into a decoded
// path and query, with the checks that keep a path inside the static root.
// No Beast here: unit-testable and cheap to include.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>

namespace relayrig::web {

struct request_target {
  std::string path;                          // percent-decoded
  std::map<std::string, std::string> query;  // percent-decoded, '+' is a space
};

// Decodes %XX escapes (and '+' as a space when `plus_is_space`). Returns nothing
// for a malformed escape ("%4", "%zz") or a decoded NUL byte.
std::optional<std::string> percent_decode(std::string_view text, bool plus_is_space);

// Splits and decodes a request target. Throws std::invalid_argument with a message
// naming what is wrong ("path: expected an absolute path starting with '/', got ...").
request_target parse_request_target(std::string_view target);

// True when the decoded path is safe to map under a static root: starts with '/',
// has no "." or ".." segment, no backslash, no empty segment in the middle, no
// control characters.
bool is_safe_static_path(std::string_view decoded_path);

}  // namespace relayrig::web
