#include "web/auth.hpp"

#include <arpa/inet.h>

#include <algorithm>

#include "web/server.hpp"
#include "web/utc.hpp"

namespace relayrig::web {
namespace {

using steady = std::chrono::steady_clock;

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// "name:port" → {name, port}; "[::1]:8080" → {"[::1]", "8080"}; no port → {name, ""}.
std::pair<std::string, std::string> split_host(std::string_view host) {
  std::size_t colon = std::string_view::npos;
  if (!host.empty() && host.front() == '[') {
    const std::size_t close = host.find(']');
    if (close != std::string_view::npos && close + 1 < host.size() && host[close + 1] == ':') colon = close + 1;
  } else {
    colon = host.rfind(':');
  }
  if (colon == std::string_view::npos) return {lower(host), ""};
  return {lower(host.substr(0, colon)), std::string(host.substr(colon + 1))};
}

constexpr std::size_t kMaxTrackedAddresses = 4096;  // failed-login history kept for at most this many clients

}  // namespace

authenticator::authenticator(auth_options options) : options_(std::move(options)) {
  if (!options_.tokens_file.empty()) tokens_ = std::make_unique<token_store>(options_.tokens_file);
}

authenticator::verdict authenticator::refused(int status, std::string error, int retry_after_s) const {
  verdict v;
  v.status = status;
  v.error = std::move(error);
  v.retry_after_s = retry_after_s;
  return v;
}

int authenticator::blocked_for_s(const std::string& peer, steady::time_point now) {
  const auto it = failures_.find(peer);
  if (it == failures_.end()) return 0;
  auto& times = it->second;
  while (!times.empty() && now - times.front() >= options_.failed_login_window) times.pop_front();
  if (times.empty()) {
    failures_.erase(it);
    return 0;
  }
  if (times.size() < options_.max_failed_logins) return 0;
  const auto wait = options_.failed_login_window - (now - times.front());
  return static_cast<int>(std::max<long long>(1, std::chrono::ceil<std::chrono::seconds>(wait).count()));
}

void authenticator::count_failure(const std::string& peer, steady::time_point now) {
  if (failures_.size() >= kMaxTrackedAddresses && !failures_.count(peer)) {
    // Bounded: forget the address whose last failure is oldest.
    auto oldest = failures_.begin();
    for (auto it = failures_.begin(); it != failures_.end(); ++it)
      if (it->second.empty() || (!oldest->second.empty() && it->second.back() < oldest->second.back())) oldest = it;
    failures_.erase(oldest);
  }
  auto& times = failures_[peer];
  times.push_back(now);
  while (times.size() > options_.max_failed_logins) times.pop_front();
}

authenticator::verdict authenticator::sign_in(std::string_view token, const std::string& peer, bool new_session) {
  if (!tokens_) {
    verdict v;
    v.who.level = role::admin;  // an open server: everyone may do everything (loopback only)
    return v;
  }
  const auto now = steady::now();
  {
    std::lock_guard lock(mutex_);
    if (const int wait = blocked_for_s(peer, now); wait > 0)
      return refused(429,
                     "token: " + std::to_string(options_.max_failed_logins) + " failed sign-ins from " + peer +
                         " within " + std::to_string(options_.failed_login_window.count()) + " s; try again in " +
                         std::to_string(wait) + " s",
                     wait);
  }
  const auto record = tokens_->verify(token);  // hashes and reads the file outside our lock
  std::lock_guard lock(mutex_);
  if (!record) {
    count_failure(peer, now);
    return refused(401, "token: expected a valid token (rig token add; revoked ones are refused), got one that is not");
  }
  verdict v;
  v.who.level = record->level;
  v.who.token_id = record->id;
  if (new_session) {
    if (sessions_.size() >= options_.max_sessions) {
      auto nearest = std::min_element(sessions_.begin(), sessions_.end(),
                                      [](const auto& a, const auto& b) { return a.second.expires < b.second.expires; });
      sessions_.erase(nearest);
    }
    v.who.session_id = random_base64url(32);
    sessions_[v.who.session_id] = {record->id, record->level, now + options_.session_lifetime,
                                   std::chrono::system_clock::now() + options_.session_lifetime};
  }
  return v;
}

authenticator::verdict authenticator::identify(std::string_view authorization, std::string_view cookie,
                                               const std::string& peer) {
  if (!tokens_) return sign_in("", peer, false);
  authorization = trim(authorization);
  if (!authorization.empty()) {
    constexpr std::string_view scheme = "bearer ";
    if (authorization.size() <= scheme.size() || lower(authorization.substr(0, scheme.size())) != scheme)
      return refused(401, "authorization: expected 'Bearer <token>', got another scheme");
    return sign_in(trim(authorization.substr(scheme.size())), peer, false);
  }
  const std::string id = cookie_value(cookie, kSessionCookie);
  if (id.empty()) return {};
  caller who;
  {
    std::lock_guard lock(mutex_);
    const auto it = sessions_.find(id);
    if (it == sessions_.end()) return {};
    if (steady::now() >= it->second.expires) {
      sessions_.erase(it);
      return {};
    }
    who = {it->second.level, it->second.token_id, id};
  }
  if (!tokens_->valid(who.token_id)) {  // revoked since the sign-in: the session ends with it
    sign_out(id);
    return {};
  }
  verdict v;
  v.who = who;
  return v;
}

void authenticator::sign_out(const std::string& session_id) {
  std::lock_guard lock(mutex_);
  sessions_.erase(session_id);
}

bool authenticator::still_valid(const caller& who) {
  if (!tokens_) return true;
  if (who.level == role::none) return false;
  if (!who.session_id.empty()) {
    std::lock_guard lock(mutex_);
    const auto it = sessions_.find(who.session_id);
    if (it == sessions_.end() || steady::now() >= it->second.expires) return false;
  }
  return tokens_->valid(who.token_id);
}

std::string authenticator::session_cookie(const std::string& session_id) const {
  return std::string(kSessionCookie) + "=" + session_id + "; Path=/; Max-Age=" +
         std::to_string(options_.session_lifetime.count()) + "; HttpOnly; SameSite=Strict" +
         (options_.secure_cookie ? "; Secure" : "");
}

std::string authenticator::cleared_cookie() const {
  return std::string(kSessionCookie) + "=; Path=/; Max-Age=0; HttpOnly; SameSite=Strict" +
         (options_.secure_cookie ? "; Secure" : "");
}

std::string authenticator::session_expiry_utc(const std::string& session_id) {
  std::lock_guard lock(mutex_);
  const auto it = sessions_.find(session_id);
  return it == sessions_.end() ? "" : utc_text(it->second.expires_wall);
}

bool host_allowed(std::string_view host_header, const std::vector<std::string>& allowed, unsigned short bound_port) {
  const auto [name, port] = split_host(trim(host_header));
  if (name.empty()) return false;
  for (const auto& entry : allowed) {
    const auto [entry_name, entry_port] = split_host(entry);
    if (entry_name != name) continue;
    const std::string want = entry_port.empty() ? std::to_string(bound_port) : entry_port;
    if (port.empty() || port == want) return true;
  }
  return false;
}

std::vector<std::string> default_allowed_hosts(const std::string& bound_address) {
  std::vector<std::string> out{"localhost", "127.0.0.1"};
  const std::string bound = bound_address.find(':') != std::string::npos ? "[" + bound_address + "]" : bound_address;
  // A wildcard address names no host a browser could use: --allowed-host must.
  if (bound != "127.0.0.1" && bound != "0.0.0.0" && bound != "[::]") out.push_back(bound);
  return out;
}

bool is_loopback_address(const std::string& address) {
  in_addr v4{};
  if (::inet_pton(AF_INET, address.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  if (::inet_pton(AF_INET6, address.c_str(), &v6) == 1) return IN6_IS_ADDR_LOOPBACK(&v6);
  return false;
}

std::string cookie_value(std::string_view cookie_header, std::string_view name) {
  while (!cookie_header.empty()) {
    const std::size_t semi = cookie_header.find(';');
    std::string_view pair = trim(cookie_header.substr(0, semi));
    cookie_header = semi == std::string_view::npos ? std::string_view{} : cookie_header.substr(semi + 1);
    const std::size_t eq = pair.find('=');
    if (eq != std::string_view::npos && trim(pair.substr(0, eq)) == name) return std::string(trim(pair.substr(eq + 1)));
  }
  return "";
}

}  // namespace relayrig::web
