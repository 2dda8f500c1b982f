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

std::string joined_methods(const std::map<std::string, route_handler, std::less<>>& methods) {
  std::string out;
  for (const auto& [method, handler] : methods) {
    if (!out.empty()) out += ", ";
    out += method;
  }
  return out;
}

}  // namespace

void route_table::add(std::string method, std::string path, route_handler handler) {
  if (path.empty() || path.front() != '/') {
    throw std::invalid_argument("route path: expected an absolute path starting with '/', got '" + path + "'");
  }
  if (!handler) throw std::invalid_argument("route handler for " + method + " " + path + ": expected a callable");
  auto& table = path.back() == '/' ? prefix_ : exact_;
  table[std::move(path)][std::move(method)] = std::move(handler);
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

dispatched_reply route_table::dispatch(const std::string& method, std::string_view target, std::string body) const {
  http_request request;
  request.method = method;
  request.body = std::move(body);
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
    try {
      dispatched_reply out;
      out.reply = handler->second(request);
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

}  // namespace relayrig::web
