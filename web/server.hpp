// relayrig::web — the HTTP/WebSocket server behind the dashboard.
//
// A small, generic server: JSON routes registered by the caller, static files for
// the dashboard, and one WebSocket endpoint (/ws) that broadcasts text frames to
// every client. Boost.Beast lives only in web/server.cpp; this header does not
// include it, so every other translation unit stays cheap to compile.
//
// Threading: start() runs the server on its own I/O threads. Route handlers and
// the WebSocket callbacks are called on those threads (one connection's calls are
// never concurrent with each other, different connections' can be): keep them
// short and thread-safe. broadcast() and stats() may be called from any thread.
// None of this is real-time safe: it allocates and locks.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "web/auth.hpp"

namespace relayrig::web {

struct http_request {
  std::string method;                       // "GET", "POST", ...
  std::string path;                         // percent-decoded, without the query, e.g. "/api/runs/17"
  std::map<std::string, std::string> query; // percent-decoded; "a=1&b" → {a:"1", b:""}
  std::string body;
  std::string client_address = {};          // the peer's IP address
  caller who = {};                             // who is calling (an admin without a token on an open server)
};

struct http_reply {
  int status = 200;
  std::string body;
  std::string content_type = "application/json";
  std::vector<std::pair<std::string, std::string>> headers = {};  // more headers (Set-Cookie, Retry-After, ...)
};

using route_handler = std::function<http_reply(const http_request&)>;

// One line of the audit log (server::on_audit): who did what, and the answer.
struct audit_record {
  std::string utc;             // ISO 8601, when the answer was sent
  std::string token_id;        // "" when not signed in (or on an open server)
  role level = role::none;
  std::string client_address;
  std::string method;          // "POST", ...; "WS" for a WebSocket's sign-in
  std::string path;            // without the query
  int status = 0;              // the HTTP status; a WebSocket's refused sign-in is 401 or 429
};

// Limits — what clients can hold, and what happens at each limit.
//
// HTTP connections and WebSocket clients are counted apart: a connection leaves the
// HTTP pool when it upgrades, so no number of WebSocket clients takes HTTP capacity.
//
// An HTTP connection is *waiting* while it has not sent a complete request header:
// just accepted, half-way through a request line or headers (a slowloris socket),
// or idle between keep-alive requests. It is *busy* from a complete header until its
// response is written. A waiting connection is closed after header_timeout; a busy
// one is bounded by request_timeout (body read, response write).
//
// A new HTTP connection from address A is admitted as follows:
//   - if A already holds max_http_per_address connections, A's oldest waiting one is
//     closed to make room; if all of A's are busy, the new one gets 503;
//   - else, if the pool holds max_http_connections, the oldest waiting one (anyone's)
//     is closed to make room; if all are busy, the new one gets 503.
// Closed to make room is counted in http_evicted, a 503 in http_refused. So a new
// request always finds room unless that many requests are in flight at once: waiting
// sockets, however many, only push each other out, oldest first. The new connection
// is itself the newest waiting one; it is pushed out only if a full pool's worth of
// newer connections arrives before its header does.
//
// A WebSocket upgrade beyond max_ws_clients, or beyond max_ws_per_address from its
// address, is answered 503 with a JSON error instead of the upgrade (ws_refused);
// clients already connected are never closed to make room.
//
// The server binds to loopback by default, where every client is 127.0.0.1: there the
// per-address limits are the effective ones (16 HTTP connections and 8 WebSocket
// clients: a browser with a few dashboard tabs).
//
// Accounts and roles (docs/web.md, "Accounts and roles"): with auth.tokens_file,
// every route needs a caller of its role (route()), signed in with
// "Authorization: Bearer <token>" or the session cookie of POST /api/login; /ws
// sends nothing until its client has signed in (the cookie on the upgrade, or a
// first message {"auth": "<token>"}). Without it the server is open, and may only
// bind a loopback address. Every request's Host must be in allowed_hosts (DNS
// rebinding), else 421. With tls_cert_file and tls_key_file every connection is TLS.
struct server_options {
  std::string address = "127.0.0.1";
  unsigned short port = 8080;                    // 0 = pick a free port (tests)
  std::string static_dir;                        // dashboard files; "" = no static files
  std::size_t max_body_bytes = 64 * 1024;        // larger request bodies → 413
  std::chrono::milliseconds header_timeout{5000};  // request line + headers of a request, and idle keep-alive
                                                   // between requests; beyond → close
  std::chrono::seconds request_timeout{30};      // body read and response write of a request, and the
                                                 // WebSocket handshake; beyond → close
  std::size_t max_http_connections = 64;         // HTTP connections (not upgraded); at the limit → see Limits
  std::size_t max_http_per_address = 16;         // HTTP connections from one client address; → see Limits
  std::size_t max_ws_clients = 64;               // WebSocket clients; beyond → 503 before the upgrade
  std::size_t max_ws_per_address = 8;            // WebSocket clients from one address; beyond → 503
  std::size_t max_ws_queue = 256;                // per-client outgoing frames; beyond → drop oldest (counted)
  std::size_t max_ws_frame_bytes = 16 * 1024;    // larger incoming frames → close 1009 (message too big)
  std::size_t io_threads = 2;                    // threads that run the server (each connection on a strand)
  std::chrono::seconds ws_idle_timeout{60};      // nothing (not even a pong) from a client for this long → close
  std::chrono::milliseconds ws_send_timeout{5000};  // a frame write to a client that does not complete in this
                                                    // long (its socket buffers full: it is not reading) → reset
                                                    // (counted in ws_slow_closed); the others are unaffected
  std::size_t ws_send_buffer_bytes = 256 * 1024;  // SO_SNDBUF of a WebSocket client's socket (0 = the kernel's
                                                  // autotuning, up to 4 MiB): what one that stops reading holds
  bool same_origin_only = true;                  // refuse (403) a browser's cross-site POST/PUT/DELETE or /ws
                                                 // upgrade: its Origin header must name this Host
  auth_options auth = {};                        // tokens file ("" = open), sessions, failed-login limit
  std::vector<std::string> allowed_hosts = {};   // Host names accepted ("name" or "name:port"); empty = the
                                                 // bound address, localhost and 127.0.0.1; beyond → 421
  std::string tls_cert_file = {};                // PEM certificate chain; with tls_key_file: TLS only
  std::string tls_key_file = {};                 // PEM private key
};

// True for 127.0.0.0/8 and ::1: the addresses an open server may bind.
bool is_loopback_address(const std::string& address);

// Builds {"error":"<what>"} with `what` escaped as a JSON string.
std::string json_error(const std::string& what);

class server {
 public:
  // Throws std::invalid_argument naming the option for a limit or timeout of 0, an
  // address beyond loopback without a tokens file, a bad tokens file, or a TLS
  // certificate or key that cannot be loaded.
  explicit server(server_options options);
  ~server();  // stop()s
  server(const server&) = delete;
  server& operator=(const server&) = delete;

  // Exact path, or every path below it if `path` ends with '/' (the longest
  // matching prefix wins; exact routes win over prefixes). Call before start().
  // A path that matches a route of another method gives 405 with an Allow header.
  // `required`: the role a caller needs (role::none: anyone); by default viewer for
  // GET and HEAD, operator for every other method. A caller not signed in gets 401,
  // one of a lower role 403. The server's own routes are POST /api/login,
  // POST /api/logout and GET /api/session (open).
  void route(std::string method, std::string path, route_handler handler, std::optional<role> required = {});

  // Called for every request that is not a GET or HEAD, and for every request
  // refused for its caller or Host (401, 403, 421, 429), with the answer's status;
  // and for each refused WebSocket sign-in. Never with a token. Call before start().
  void on_audit(std::function<void(const audit_record&)> sink);

  // Called for each incoming text frame that is a JSON object whose "type" is not
  // "ping" (the server answers {"type":"ping"} with {"type":"pong"} itself). The
  // returned text is sent to that client ("" = no reply); an exception becomes an
  // error frame {"type":"error","error":"..."}. Call before start().
  void on_ws_message(std::function<std::string(const std::string& text)> handler);

  // The greeting sent to each new /ws client before any broadcast ("" = none).
  // Call before start().
  void on_ws_connect(std::function<std::string()> greeting);

  // Binds and listens (throws std::runtime_error naming address:port on failure),
  // then serves on io_threads threads of its own.
  void start();

  // Stops accepting, closes WebSocket clients with 1001 (going away), waits up to
  // one second for them, then ends every connection and joins the threads.
  // Idempotent; also called by the destructor. Not from a handler (it joins the
  // threads that run them).
  void stop();

  unsigned short port() const;  // the bound port (valid after start())

  // Thread-safe, also against stop(); does nothing before start() or after stop().
  // One immutable shared buffer is queued to every /ws client; a client whose
  // queue holds max_ws_queue frames loses its oldest unsent frame (counted).
  void broadcast(std::string text);

  struct statistics {
    std::uint64_t http_requests = 0;      // complete HTTP requests answered (any status)
    std::uint64_t http_errors = 0;        // of those, status >= 400 (plus unparseable requests)
    std::uint64_t ws_clients = 0;         // WebSocket clients connected now
    std::uint64_t ws_frames_sent = 0;     // frames written to clients
    std::uint64_t ws_frames_dropped = 0;  // frames dropped by full client queues
    std::uint64_t ws_bad_frames = 0;      // binary, non-JSON, non-UTF-8 or oversized incoming frames
    std::uint64_t ws_slow_closed = 0;     // clients reset because a write to them outlasted ws_send_timeout
    std::uint64_t ws_refused = 0;         // upgrades answered 503: max_ws_clients or max_ws_per_address reached
    std::uint64_t http_connections = 0;   // HTTP connections open now (waiting or busy; see Limits)
    std::uint64_t http_in_flight = 0;     // of those, busy now: a complete request header read, not yet answered
    std::uint64_t http_evicted = 0;       // waiting connections closed to make room for a new one
    std::uint64_t http_refused = 0;       // new connections answered 503: the connections in the way all busy
    std::uint64_t http_header_timeouts = 0;  // connections closed with part of a request header after
                                             // header_timeout (an idle keep-alive closed is not counted)
  };
  statistics stats() const;

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

}  // namespace relayrig::web
