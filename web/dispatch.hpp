// What the server answers to one HTTP request: routes, static files and every
// error reply, independent of the transport (web/server.cpp only moves bytes).
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>

#include "web/server.hpp"

namespace relayrig::web {

struct dispatched_reply {
  http_reply reply;
  std::string allow;         // for 405: the methods the path accepts, e.g. "GET, POST"
  bool head_only = false;    // HEAD: send the headers of the GET reply without its body
  bool no_cache = false;     // static files: revalidate on each load (the dashboard changes under a dev)
};

class route_table {
 public:
  // `required` as server::route (default: viewer for GET and HEAD, operator otherwise).
  void add(std::string method, std::string path, route_handler handler, std::optional<role> required = {});
  void set_static_dir(std::string dir) { static_dir_ = std::move(dir); }
  // POST /api/login, POST /api/logout and GET /api/session, answered by `auth`
  // (which must outlive the table).
  void add_session_routes(authenticator& auth);

  // Never throws: handler exceptions become 500 replies. `client_address` and
  // `who` are handed to the handler; a caller below the route's role gets 401
  // (not signed in) or 403. Static files are open to anyone.
  dispatched_reply dispatch(const std::string& method, std::string_view target, std::string body,
                            const std::string& client_address = {}, const caller& who = {role::admin, {}, {}}) const;

 private:
  struct route {
    route_handler handler;
    role required = role::none;
  };
  // path → method → route
  using by_method = std::map<std::string, route, std::less<>>;
  const by_method* find(const std::string& path) const;
  dispatched_reply serve_static(const std::string& method, const std::string& path) const;

  std::map<std::string, by_method, std::less<>> exact_;
  std::map<std::string, by_method, std::less<>> prefix_;  // keys end with '/'
  std::string static_dir_;
};

}  // namespace relayrig::web
