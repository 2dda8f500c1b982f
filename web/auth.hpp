// relayrig::web — who is calling: bearer tokens, browser sessions, failed-login
// limits and the Host allowlist, independent of the transport (web/server.cpp
// asks; nothing here includes Beast). docs/web.md, "Accounts and roles", and
// docs/security.md, "HTTP", describe the rules; this is their one implementation.
//
// Thread-safe; not real-time (allocates, locks).
#pragma once

#include <chrono>
#include <cstddef>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "web/tokens.hpp"

namespace relayrig::web {

// Who made a request, once identified.
struct caller {
  role level = role::none;  // none: not signed in
  std::string token_id;     // the token's id; "" when not signed in, or on an open server
  std::string session_id;   // the browser session it came through ("" for a bearer token)
};

struct auth_options {
  std::string tokens_file;                                  // "" = open: no sign-in, every caller an admin
  std::chrono::seconds session_lifetime{std::chrono::hours(12)};  // a session cookie's expiry
  std::size_t max_sessions = 1024;                          // beyond: the session nearest its expiry ends
  std::size_t max_failed_logins = 5;                        // per client address within failed_login_window;
  std::chrono::seconds failed_login_window{10};             // then every sign-in from it → 429 until one ages out
  bool secure_cookie = false;                               // the cookie's Secure attribute (TLS)
};

// The name of the session cookie.
inline constexpr std::string_view kSessionCookie = "relayrig_session";

class authenticator {
 public:
  // Reads the tokens file if one is named (throws std::invalid_argument naming it).
  explicit authenticator(auth_options options);

  bool open() const { return !tokens_; }
  const auth_options& options() const { return options_; }

  struct verdict {
    caller who;
    int status = 0;           // 0: identified (or no credentials); else 401 or 429
    std::string error;        // for the JSON error body
    int retry_after_s = 0;    // with 429
  };
  // The caller of a request with these Authorization and Cookie header values
  // ("" when absent) from client address `peer`. An Authorization header wins over
  // the cookie. No credentials → level none, status 0 (open routes still serve);
  // a token that is not valid → 401, and a failure counted against `peer`; a
  // stale or unknown session cookie counts as no credentials.
  verdict identify(std::string_view authorization, std::string_view cookie, const std::string& peer);
  // A token presented to sign in (POST /api/login, the WebSocket's first message):
  // its caller, or 401/429. With `new_session`, a session is opened for it.
  verdict sign_in(std::string_view token, const std::string& peer, bool new_session);
  void sign_out(const std::string& session_id);
  // Whether `who` is still signed in: its token not revoked, its session not expired.
  bool still_valid(const caller& who);

  // Set-Cookie values: the session's, and one that clears it.
  std::string session_cookie(const std::string& session_id) const;
  std::string cleared_cookie() const;
  // When a session ends, as ISO 8601 UTC ("" for no such session).
  std::string session_expiry_utc(const std::string& session_id);

 private:
  struct session {
    std::string token_id;
    role level = role::none;
    std::chrono::steady_clock::time_point expires;
    std::chrono::system_clock::time_point expires_wall;
  };
  // 0 when `peer` may try; else the seconds until it may again.
  int blocked_for_s(const std::string& peer, std::chrono::steady_clock::time_point now);
  void count_failure(const std::string& peer, std::chrono::steady_clock::time_point now);
  verdict refused(int status, std::string error, int retry_after_s = 0) const;

  auth_options options_;
  std::unique_ptr<token_store> tokens_;
  std::mutex mutex_;
  std::map<std::string, session> sessions_;  // by session id
  std::map<std::string, std::deque<std::chrono::steady_clock::time_point>> failures_;  // by client address
};

// The Host allowlist (server_options::allowed_hosts). A request's Host header
// "name[:port]" is accepted when its name (case-insensitive; an IPv6 address in
// brackets) is an entry's, and its port, if it names one, is the entry's port
// or, for an entry without a port, `bound_port`. An empty Host is refused.
bool host_allowed(std::string_view host_header, const std::vector<std::string>& allowed, unsigned short bound_port);
// The default list: the bound address, "localhost" and "127.0.0.1" (and "[::1]" for ::1).
std::vector<std::string> default_allowed_hosts(const std::string& bound_address);

// The value of cookie `name` in a Cookie header ("a=1; relayrig_session=xyz"), or "".
std::string cookie_value(std::string_view cookie_header, std::string_view name);

}  // namespace relayrig::web
