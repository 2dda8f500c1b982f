// relayrig::web — the tokens file: who may use the dashboard, and in which role
// (docs/deploy.md, "Tokens"; docs/security.md, "HTTP").
//
// A token is 32 random bytes from OpenSSL's RAND_bytes, written as base64url (43
// characters). It is shown once, when `rig token add` makes it; the file keeps
// only its SHA-256 (OpenSSL EVP) beside an id, a role and the time it was made,
// so that reading the file gives nobody a token. The file is written with mode
// 0600 (replaced atomically: written beside, then renamed), and a file that other
// users may read is refused. A presented token is hashed and compared with every
// record's hash in constant time (CRYPTO_memcmp), whatever matches first.
//
// Not real-time: everything here allocates, and token_store locks.
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace relayrig::web {

// What a caller may do, in increasing order: a role includes those below it.
// `none` is a caller who has not signed in (open routes only).
enum class role : int {
  none = 0,
  viewer = 1,     // reads everything; may press the emergency stop
  operator_ = 2,  // also starts, aborts and resumes campaigns, changes scenarios ("operator" is a C++ keyword)
  admin = 3,      // also reads the audit log
};
const char* role_name(role r);  // "none", "viewer", "operator", "admin"
// "viewer" | "operator" | "admin"; nothing for another name.
std::optional<role> role_of_name(std::string_view name);

struct token_record {
  std::string id;           // "t-" and 8 hex digits; names the token in lists and the audit log
  role level = role::viewer;
  std::string created_utc;  // ISO 8601
  std::string sha256_hex;   // SHA-256 of the token text, 64 lower-case hex digits
  std::string revoked_utc;  // "" while the token is valid
};

// `bytes` random bytes (RAND_bytes) as unpadded base64url. Throws std::runtime_error
// if OpenSSL's generator fails.
std::string random_base64url(std::size_t bytes);
std::string sha256_hex(std::string_view text);
// Equal length and bytes, in time that depends only on the length (CRYPTO_memcmp).
bool equal_in_constant_time(std::string_view a, std::string_view b);

// The file's records. Throws std::invalid_argument "tokens file 'F': <what>" for a
// file that is missing, readable by other users, or not in the format.
std::vector<token_record> read_tokens_file(const std::string& path);

struct added_token {
  std::string id;
  std::string token;  // the secret: printed once, never stored
};
// Adds a token of role `level` (creating the file, mode 0600, if absent) and returns it.
added_token add_token(const std::string& path, role level);
// Marks token `id` revoked; false if the file has no token of that id.
bool revoke_token(const std::string& path, const std::string& id);

// The tokens of a running server: a token presented is checked against the file
// as it is now (re-read when it changes, at most every 500 ms), so `rig token
// revoke` takes effect without a restart. Thread-safe.
class token_store {
 public:
  // Reads the file (throws as read_tokens_file).
  explicit token_store(std::string path);

  // The valid (not revoked) record whose hash is the token's, if any.
  std::optional<token_record> verify(std::string_view token);
  // Whether token `id` is still valid (not revoked, still in the file).
  bool valid(const std::string& id);
  const std::string& path() const { return path_; }

 private:
  void refresh();  // the caller holds the lock

  std::string path_;
  std::mutex mutex_;
  std::vector<token_record> records_;
  std::chrono::steady_clock::time_point checked_{};
  std::int64_t mtime_ns_ = 0, size_ = 0, inode_ = 0;
};

}  // namespace relayrig::web
