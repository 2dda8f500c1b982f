#include "web/dispatch.hpp"

#include <exception>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "web/request_target.hpp"
#include "web/static_files.hpp"

namespace relayrig::web {

std::string json_error(const std::string& what) {
  // dump() with replacement keeps a reply valid JSON even if `what` quotes
  // bytes that are not UTF-8 (a client's bad path, say).
  return nlohmann::json{{"error", what}}.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

namespace {

dispatched_reply error_reply(int status, const std::string& what) {
  dispatched_reply out;
  out.reply.status = status;
  out.reply.body = json_error(what);
  return out;
}

template <class Methods>
std::string joined_methods(const Methods& methods) {
  std::string out;
  for (const auto& [method, handler] : methods) {
    if (!out.empty()) out += ", ";
    out += method;
  }
  return out;
}

}  // namespace

void route_table::add(std::string method, std::string path, route_handler handler, std::optional<role> required) {
  if (path.empty() || path.front() != '/') {
    throw std::invalid_argument("route path: expected an absolute path starting with '/', got '" + path + "'");
  }
  if (!handler) throw std::invalid_argument("route handler for " + method + " " + path + ": expected a callable");
  const role level = required ? *required : method == "GET" || method == "HEAD" ? role::viewer : role::operator_;
  auto& table = path.back() == '/' ? prefix_ : exact_;
  table[std::move(path)][std::move(method)] = route{std::move(handler), level};
}

const route_table::by_method* route_table::find(const std::string& path) const {
  if (auto it = exact_.find(path); it != exact_.end()) return &it->second;
  // Longest matching prefix: walk back from the last '/' of the path.
  for (std::size_t end = path.size(); end > 0;) {
    const std::size_t slash = path.rfind('/', end - 1);
    if (slash == std::string::npos) break;
    if (auto it = prefix_.find(std::string_view(path).substr(0, slash + 1)); it != prefix_.end()) return &it->second;
    end = slash;
  }
  return nullptr;
}

dispatched_reply route_table::dispatch(const std::string& method, std::string_view target, std::string body,
                                       const std::string& client_address, const caller& who) const {
  http_request request;
  request.method = method;
  request.body = std::move(body);
  request.client_address = client_address;
  request.who = who;
  try {
    request_target parsed = parse_request_target(target);
    request.path = std::move(parsed.path);
    request.query = std::move(parsed.query);
  } catch (const std::invalid_argument& e) {
    return error_reply(400, e.what());
  }

  if (const by_method* methods = find(request.path)) {
    const auto handler = methods->find(method);
    if (handler == methods->end()) {
      dispatched_reply out = error_reply(405, "method: " + request.path + " accepts " + joined_methods(*methods) +
                                                  ", got " + method);
      out.allow = joined_methods(*methods);
      return out;
    }
    if (who.level < handler->second.required) {
      if (who.level == role::none) {
        dispatched_reply out = error_reply(
            401, "authorization: " + method + " " + request.path + " needs a signed-in " +
                     role_name(handler->second.required) +
                     " ('Authorization: Bearer <token>', or the session of POST /api/login), got none");
        out.reply.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"relayrig\"");
        return out;
      }
      return error_reply(403, "role: " + method + " " + request.path + " needs " + role_name(handler->second.required) +
                                  ", token " + who.token_id + " is " + role_name(who.level));
    }
    try {
      dispatched_reply out;
      out.reply = handler->second.handler(request);
      if (out.reply.status < 200 || out.reply.status > 599) {
        return error_reply(500, "handler for " + method + " " + request.path + ": expected an HTTP status in [200, 599], got " +
                                    std::to_string(out.reply.status));
      }
      return out;
    } catch (const std::exception& e) {
      return error_reply(500, "handler for " + method + " " + request.path + " failed: " + e.what());
    } catch (...) {
      return error_reply(500, "handler for " + method + " " + request.path + " failed: unknown exception");
    }
  }
  if (!static_dir_.empty()) return serve_static(method, request.path);
  return error_reply(404, "path: no route for " + method + " " + request.path);
}

dispatched_reply route_table::serve_static(const std::string& method, const std::string& path) const {
  if (!is_safe_static_path(path)) {
    return error_reply(400, "path: expected a file path without '.', '..', '//', '\\' or control characters, got '" +
                                path + "'");
  }
  const auto file = resolve_static_file(static_dir_, path);
  if (!file) return error_reply(404, "path: no route or file for " + method + " " + path);
  if (method != "GET" && method != "HEAD") {
    dispatched_reply out = error_reply(405, "method: static file " + path + " accepts GET, HEAD, got " + method);
    out.allow = "GET, HEAD";
    return out;
  }
  dispatched_reply out;
  try {
    out.reply.body = read_whole_file(*file);
  } catch (const std::exception& e) {
    return error_reply(500, std::string("static file: ") + e.what());
  }
  out.reply.content_type = mime_type_for(file->filename().string());
  out.head_only = method == "HEAD";
  out.no_cache = true;
  return out;
}

void route_table::add_session_routes(authenticator& auth) {
  // The session's shape (docs/web.md, rest/session), for GET /api/session and the answers to login and logout.
  auto session_json = [&auth](const caller& who) {
    const bool signed_in = who.level != role::none;
    const std::string expires = who.session_id.empty() ? "" : auth.session_expiry_utc(who.session_id);
    return nlohmann::json{{"auth", auth.open() ? "open" : "tokens"},
                          {"signed_in", signed_in},
                          {"role", signed_in ? nlohmann::json(role_name(who.level)) : nlohmann::json(nullptr)},
                          {"token_id", who.token_id.empty() ? nlohmann::json(nullptr) : nlohmann::json(who.token_id)},
                          {"expires_utc", expires.empty() ? nlohmann::json(nullptr) : nlohmann::json(expires)}}
        .dump();
  };
  add("GET", "/api/session", [session_json](const http_request& r) { return http_reply{200, session_json(r.who)}; },
      role::none);
  add("POST", "/api/login",
      [&auth, session_json](const http_request& r) {
        if (auth.open())
          return http_reply{400, json_error("token: this server is open (started without --tokens); there is "
                                            "nothing to sign in to")};
        const nlohmann::json body = nlohmann::json::parse(r.body, nullptr, false);
        if (body.is_discarded() || !body.is_object())
          return http_reply{400, json_error("body: expected a JSON object {\"token\": \"<token>\"}")};
        const auto token = body.find("token");
        if (token == body.end() || !token->is_string())
          return http_reply{400, json_error("token: expected a string, got " +
                                            (token == body.end() ? std::string("none") : std::string(token->type_name())))};
        const auto v = auth.sign_in(token->get<std::string>(), r.client_address, true);
        if (v.status != 0) {
          http_reply out{v.status, json_error(v.error)};
          if (v.retry_after_s > 0) out.headers.emplace_back("Retry-After", std::to_string(v.retry_after_s));
          return out;
        }
        http_reply out{200, session_json(v.who)};
        out.headers.emplace_back("Set-Cookie", auth.session_cookie(v.who.session_id));
        return out;
      },
      role::none);
  add("POST", "/api/logout",
      [&auth, session_json](const http_request& r) {
        if (!r.who.session_id.empty()) auth.sign_out(r.who.session_id);
        http_reply out{200, session_json(auth.open() ? r.who : caller{})};
        if (!auth.open()) out.headers.emplace_back("Set-Cookie", auth.cleared_cookie());
        return out;
      },
      role::none);
}

}  // namespace relayrig::web
