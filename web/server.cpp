// The only translation unit of RelayRig that includes Boost.Beast (it costs ~40 s
// and ~0.9 GB to compile). Structure after Beast's chat-multi and advanced_server
// examples: shared_state, listener, http_session, websocket_session, with what they
// lack added: bounded per-client queues, body and frame limits, timeouts, the
// connection limits of server.hpp ("Limits", kept by connection_pool) and a
// graceful stop.
//
// Every connection runs on its own strand; completion handlers hold the session
// alive through shared_from_this(); a session has at most one write in flight; a
// broadcast is one immutable shared buffer queued to each client, with the list of
// clients copied under the lock and the sends made outside it.
//
// The sessions are templates over their stream, a plain tcp_stream or an
// ssl_stream over one (TLS, after Beast's advanced_server_flex example): one
// server serves either, never both. Who is calling is web/auth.hpp's business;
// this file asks it and answers.
#include "web/server.hpp"

#include <algorithm>
#include <atomic>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <stdexcept>
#include <thread>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

#include <boost/asio/dispatch.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/beast/websocket/ssl.hpp>
#include <nlohmann/json.hpp>

#include "web/dispatch.hpp"
#include "web/utc.hpp"

namespace relayrig::web {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using error_code = beast::error_code;
using plain_stream = beast::tcp_stream;
using tls_stream = beast::ssl_stream<beast::tcp_stream>;
template <class Stream>
constexpr bool is_tls = std::is_same_v<Stream, tls_stream>;

constexpr const char* server_name = "relayrig-web";
constexpr std::string_view ws_path = "/ws";

std::string error_frame(const std::string& what) {
  return nlohmann::json{{"type", "error"}, {"error", what}}.dump(-1, ' ', false,
                                                                  nlohmann::json::error_handler_t::replace);
}

// What the connection pool and the broadcast need of a session, whatever its stream.
class pooled_http_session {
 public:
  virtual ~pooled_http_session() = default;
  virtual void evict() = 0;  // any thread: close this (waiting) connection, which the pool has let go
};
class ws_subscriber {
 public:
  virtual ~ws_subscriber() = default;
  virtual void send(std::shared_ptr<const std::string> frame) = 0;  // any thread
  virtual void close() = 0;                                         // any thread: 1001 after what is queued
};


// The admission rule of server.hpp ("Limits") and the connections it counts. The
// HTTP pool is at most max_http_connections entries, so the linear scans below
// are short; they run once per accepted connection, not per request.
class connection_pool {
 public:
  explicit connection_pool(const server_options& o) : options_(o) {}

  struct admission {
    std::uint64_t id = 0;                 // 0: refused
    std::string refusal;                  // why, for the 503
    std::weak_ptr<pooled_http_session> evicted;  // to be closed by the caller (outside the lock)
  };

  admission admit_http(const net::ip::address& peer, std::weak_ptr<pooled_http_session> session) {
    std::lock_guard lock(mutex_);
    admission out;
    std::size_t from_peer = 0;
    for (const auto& [id, c] : http_) from_peer += c.peer == peer ? 1 : 0;
    const bool peer_full = from_peer >= options_.max_http_per_address;
    if (peer_full || http_.size() >= options_.max_http_connections) {
      const auto victim = oldest_waiting(peer_full ? &peer : nullptr);
      if (victim == http_.end()) {
        ++http_refused_;
        out.refusal = peer_full ? "connections: at most " + std::to_string(options_.max_http_per_address) +
                                      " HTTP connections per address (" + peer.to_string() +
                                      ") with a request in flight at once; try again later"
                                : "connections: at most " + std::to_string(options_.max_http_connections) +
                                      " HTTP connections with a request in flight at once; try again later";
        return out;
      }
      ++http_evicted_;
      out.evicted = std::move(victim->second.session);
      http_.erase(victim);
    }
    out.id = ++last_id_;
    http_.emplace(out.id, http_connection{std::move(session), peer, ++last_stamp_, true});
    return out;
  }

  // The connection has a complete request header. False if it was evicted meanwhile.
  bool mark_busy(std::uint64_t id) {
    std::lock_guard lock(mutex_);
    const auto it = http_.find(id);
    if (it == http_.end()) return false;
    it->second.waiting = false;
    return true;
  }
  // The connection waits for its next request header: the newest waiting one, unless it already waited.
  bool mark_waiting(std::uint64_t id) {
    std::lock_guard lock(mutex_);
    const auto it = http_.find(id);
    if (it == http_.end()) return false;
    if (!it->second.waiting) it->second.waiting_since = ++last_stamp_;
    it->second.waiting = true;
    return true;
  }
  void leave_http(std::uint64_t id) {
    std::lock_guard lock(mutex_);
    http_.erase(id);
  }

  // "" when a WebSocket client from `peer` may upgrade (its place is then held until
  // release_ws), else why not.
  std::string reserve_ws(const net::ip::address& peer) {
    std::lock_guard lock(mutex_);
    std::size_t& from_peer = ws_by_peer_[peer];
    std::string refusal;
    if (ws_total_ >= options_.max_ws_clients) {
      refusal = "ws_clients: at most " + std::to_string(options_.max_ws_clients) +
                " WebSocket clients at once; try again later";
    } else if (from_peer >= options_.max_ws_per_address) {
      refusal = "ws_clients: at most " + std::to_string(options_.max_ws_per_address) +
                " WebSocket clients per address (" + peer.to_string() + ") at once; try again later";
    }
    if (!refusal.empty()) {
      ++ws_refused_;
      if (from_peer == 0) ws_by_peer_.erase(peer);
      return refusal;
    }
    ++from_peer;
    ++ws_total_;
    return refusal;
  }
  void release_ws(const net::ip::address& peer) {
    std::lock_guard lock(mutex_);
    const auto it = ws_by_peer_.find(peer);
    if (it == ws_by_peer_.end()) return;
    --ws_total_;
    if (--it->second == 0) ws_by_peer_.erase(it);
  }

  void fill(server::statistics& out) const {
    std::lock_guard lock(mutex_);
    out.ws_refused = ws_refused_;
    out.http_connections = http_.size();
    out.http_in_flight = static_cast<std::uint64_t>(
        std::count_if(http_.begin(), http_.end(), [](const auto& entry) { return !entry.second.waiting; }));
    out.http_evicted = http_evicted_;
    out.http_refused = http_refused_;
  }

 private:
  struct http_connection {
    std::weak_ptr<pooled_http_session> session;
    net::ip::address peer;
    std::uint64_t waiting_since = 0;  // a stamp, larger = newer
    bool waiting = true;              // no complete request header yet
  };
  using http_map = std::unordered_map<std::uint64_t, http_connection>;

  // Of `peer` only, if given.
  http_map::iterator oldest_waiting(const net::ip::address* peer) {
    auto oldest = http_.end();
    for (auto it = http_.begin(); it != http_.end(); ++it) {
      const http_connection& c = it->second;
      if (!c.waiting || (peer && c.peer != *peer)) continue;
      if (oldest == http_.end() || c.waiting_since < oldest->second.waiting_since) oldest = it;
    }
    return oldest;
  }

  const server_options& options_;
  mutable std::mutex mutex_;
  http_map http_;
  std::map<net::ip::address, std::size_t> ws_by_peer_;
  std::size_t ws_total_ = 0;
  std::uint64_t last_id_ = 0;
  std::uint64_t last_stamp_ = 0;
  std::uint64_t http_evicted_ = 0;
  std::uint64_t http_refused_ = 0;
  std::uint64_t ws_refused_ = 0;
};

// What all connections share: options, routes, callbacks, counters, the
// connection pool and the list of WebSocket subscribers.
class shared_state {
 public:
  explicit shared_state(server_options o)
      : options(std::move(o)),
        pool(options),
        auth(auth_with_cookie_security(options)),
        allowed_hosts(options.allowed_hosts.empty() ? default_allowed_hosts(options.address) : options.allowed_hosts) {
    if (!options.tls_cert_file.empty()) tls.emplace(load_tls(options));
  }

  const server_options options;
  route_table routes;
  std::function<std::string(const std::string&)> on_message;
  std::function<std::string()> on_connect;
  std::function<void(const audit_record&)> on_audit;
  connection_pool pool;
  authenticator auth;
  const std::vector<std::string> allowed_hosts;
  std::optional<net::ssl::context> tls;
  std::atomic<unsigned short> port{0};  // bound, for the Host check

  std::atomic<std::uint64_t> http_requests{0};
  std::atomic<std::uint64_t> http_errors{0};
  std::atomic<std::uint64_t> http_header_timeouts{0};
  std::atomic<std::uint64_t> ws_clients{0};
  std::atomic<std::uint64_t> ws_frames_sent{0};
  std::atomic<std::uint64_t> ws_frames_dropped{0};
  std::atomic<std::uint64_t> ws_bad_frames{0};
  std::atomic<std::uint64_t> ws_slow_closed{0};
  std::atomic<bool> stopping{false};

  void audit(std::string method, std::string path, int status, const caller& who, const std::string& peer) {
    if (!on_audit) return;
    try {
      on_audit({utc_text(), who.token_id, who.level, peer, std::move(method), std::move(path), status});
    } catch (const std::exception&) {
      // A full disk must not take the answer with it; the sink reports its own failures.
    }
  }

  void join(ws_subscriber* session, std::weak_ptr<ws_subscriber> handle) {
    std::lock_guard lock(mutex_);
    sessions_.emplace(session, std::move(handle));
    ws_clients.fetch_add(1);
  }
  void leave(ws_subscriber* session) {
    std::lock_guard lock(mutex_);
    if (sessions_.erase(session) != 0) ws_clients.fetch_sub(1);
  }
  // A copy, so that sending happens outside the lock.
  std::vector<std::weak_ptr<ws_subscriber>> subscribers() const {
    std::lock_guard lock(mutex_);
    std::vector<std::weak_ptr<ws_subscriber>> out;
    out.reserve(sessions_.size());
    for (const auto& [key, handle] : sessions_) out.push_back(handle);
    return out;
  }

  void count_reply(unsigned status) {
    http_requests.fetch_add(1);
    if (status >= 400) http_errors.fetch_add(1);
  }

 private:
  static auth_options auth_with_cookie_security(const server_options& o) {
    auth_options a = o.auth;
    a.secure_cookie = a.secure_cookie || !o.tls_cert_file.empty();  // a TLS server's cookie never travels in clear
    return a;
  }
  static net::ssl::context load_tls(const server_options& o) {
    net::ssl::context ctx(net::ssl::context::tls_server);
    ctx.set_options(net::ssl::context::default_workarounds | net::ssl::context::no_sslv2 |
                    net::ssl::context::no_sslv3 | net::ssl::context::no_tlsv1 | net::ssl::context::no_tlsv1_1 |
                    net::ssl::context::single_dh_use);
    error_code ec;
    ctx.use_certificate_chain_file(o.tls_cert_file, ec);
    if (ec)
      throw std::invalid_argument("web server: tls_cert_file: cannot load a PEM certificate chain from '" +
                                  o.tls_cert_file + "': " + ec.message());
    ctx.use_private_key_file(o.tls_key_file, net::ssl::context::pem, ec);
    if (ec)
      throw std::invalid_argument("web server: tls_key_file: cannot load a PEM private key from '" + o.tls_key_file +
                                  "': " + ec.message());
    if (SSL_CTX_check_private_key(ctx.native_handle()) != 1)
      throw std::invalid_argument("web server: tls_key_file: the key in '" + o.tls_key_file +
                                  "' is not the key of the certificate in '" + o.tls_cert_file + "'");
    return ctx;
  }

  mutable std::mutex mutex_;
  std::unordered_map<ws_subscriber*, std::weak_ptr<ws_subscriber>> sessions_;
};

// A WebSocket client's place in the pool, reserved by connection_pool::reserve_ws
// before the upgrade and released with the session.
class ws_place {
 public:
  ws_place(std::shared_ptr<shared_state> state, net::ip::address peer)
      : state_(std::move(state)), peer_(std::move(peer)) {}
  ws_place(ws_place&& other) noexcept : state_(std::move(other.state_)), peer_(other.peer_) {}
  ws_place& operator=(ws_place&&) = delete;
  ws_place(const ws_place&) = delete;
  ~ws_place() {
    if (state_) state_->pool.release_ws(peer_);
  }

 private:
  std::shared_ptr<shared_state> state_;
  net::ip::address peer_;
};

// ---------------------------------------------------------------------------
// websocket_session: one /ws client.
//
// A client not signed in by the upgrade's cookie is sent nothing, not even the
// greeting, until its first message {"auth": "<token>"} signs it in; anything
// else first, a refused token or header_timeout without a message closes it with
// 1008 (policy violation). A signed-in client whose token is revoked (or whose
// session ends) is closed with 1008 at the next broadcast, checked at most once a second.
template <class Stream>
class websocket_session : public ws_subscriber, public std::enable_shared_from_this<websocket_session<Stream>> {
 public:
  websocket_session(Stream&& stream, std::shared_ptr<shared_state> state, ws_place place, caller who,
                    std::string peer)
      : ws_(std::move(stream)),
        state_(std::move(state)),
        place_(std::move(place)),
        who_(std::move(who)),
        peer_(std::move(peer)),
        auth_deadline_(ws_.get_executor()),
        send_deadline_(ws_.get_executor()) {}

  ~websocket_session() override { state_->leave(this); }

  void run(http::request<http::string_body> upgrade) {
    const server_options& o = state_->options;
    beast::get_lowest_layer(ws_).expires_never();  // the websocket stream's own timeouts take over
    if (o.ws_send_buffer_bytes > 0) {
      // Bounded, instead of the kernel's autotuning up to net.ipv4.tcp_wmem's maximum (4 MiB here): what a
      // client that stops reading holds in the kernel, and how soon its writes stall (ws_send_timeout).
      error_code ignored;
      beast::get_lowest_layer(ws_).socket().set_option(
          net::socket_base::send_buffer_size(static_cast<int>(std::min<std::size_t>(o.ws_send_buffer_bytes, 1 << 30))),
          ignored);
    }
    websocket::stream_base::timeout timeouts{};
    timeouts.handshake_timeout = o.request_timeout;
    timeouts.idle_timeout = o.ws_idle_timeout;
    timeouts.keep_alive_pings = true;  // a silent peer gets a ping at half the idle time
    ws_.set_option(timeouts);
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(http::field::server, server_name); }));
    ws_.read_message_max(o.max_ws_frame_bytes);
    ws_.auto_fragment(false);  // one message, one frame: simplest for every client
    ws_.async_accept(upgrade, beast::bind_front_handler(&websocket_session::on_accept, this->shared_from_this()));
  }

  // Any thread: queue a broadcast frame to this client (on its strand).
  void send(std::shared_ptr<const std::string> frame) override {
    net::post(ws_.get_executor(),
              beast::bind_front_handler(&websocket_session::deliver, this->shared_from_this(), std::move(frame)));
  }

  // Any thread: send what is queued ahead, then close with 1001 (going away).
  void close() override {
    net::post(ws_.get_executor(), [self = this->shared_from_this()] {
      self->begin_close(websocket::close_code::going_away, "server stopping");
    });
  }

 private:
  bool signed_in() const { return who_.level != role::none; }

  void on_accept(error_code ec) {
    if (ec) return;  // handshake failed or timed out: the session ends here
    if (signed_in()) {
      begin_session();
    } else {
      auth_deadline_.expires_after(state_->options.header_timeout);
      auth_deadline_.async_wait([self = this->shared_from_this()](error_code wait_ec) {
        if (wait_ec || self->signed_in()) return;
        self->refuse_sign_in(401, "auth: expected {\"auth\": \"<token>\"} as the first message within " +
                                      std::to_string(self->state_->options.header_timeout.count()) + " ms");
      });
    }
    do_read();
  }

  // Greeting, then broadcasts.
  void begin_session() {
    auth_deadline_.cancel();
    last_checked_ = std::chrono::steady_clock::now();
    if (state_->on_connect) {
      std::string greeting;
      try {
        greeting = state_->on_connect();
      } catch (const std::exception& e) {
        greeting = error_frame(std::string("greeting failed: ") + e.what());
      }
      if (!greeting.empty()) enqueue(std::make_shared<const std::string>(std::move(greeting)));
    }
    // Joined on the strand after the greeting is queued: any broadcast comes after it.
    state_->join(this, this->weak_from_this());
    if (state_->stopping.load()) begin_close(websocket::close_code::going_away, "server stopping");
  }

  void refuse_sign_in(int status, const std::string& why) {
    state_->audit("WS", std::string(ws_path), status, who_, peer_);
    enqueue(std::make_shared<const std::string>(error_frame(why)));
    begin_close(websocket::close_code::policy_error, status == 429 ? "too many failed sign-ins" : "not signed in");
  }

  // The first message of a client not signed in: {"auth": "<token>"} or nothing.
  void sign_in(const std::string& text) {
    const nlohmann::json message = nlohmann::json::parse(text, nullptr, false);
    const auto token = message.is_object() ? message.find("auth") : message.end();
    if (!message.is_object() || token == message.end() || !token->is_string())
      return refuse_sign_in(401, "auth: expected {\"auth\": \"<token>\"} as the first message (or the session cookie "
                                 "of POST /api/login on the upgrade), got another message");
    const auto v = state_->auth.sign_in(token->get<std::string>(), peer_, false);
    if (v.status != 0) return refuse_sign_in(v.status, v.error);
    who_ = v.who;
    enqueue(std::make_shared<const std::string>(
        nlohmann::json{{"type", "auth"}, {"role", role_name(who_.level)}, {"token_id", who_.token_id}}.dump()));
    begin_session();
  }

  void do_read() {
    ws_.async_read(buffer_, beast::bind_front_handler(&websocket_session::on_read, this->shared_from_this()));
  }

  void on_read(error_code ec, std::size_t bytes) {
    if (ec) {
      send_deadline_.cancel();  // the session ends: its timer must not keep it (and its place) alive
      // Beast has already failed the connection for these (1009 too big, 1007 bad UTF-8, 1002 protocol).
      // A normal close, a timeout or a reset is not the client's bad frame.
      if (ec.category() == error_code(websocket::error::closed).category() && ec != websocket::error::closed) {
        state_->ws_bad_frames.fetch_add(1);
      }
      return;
    }
    if (close_requested_) return;  // refused or stopping: nothing more is read
    const std::string text = beast::buffers_to_string(buffer_.data());
    buffer_.consume(buffer_.size());
    if (!signed_in()) {
      if (!ws_.got_text()) return refuse_sign_in(401, "auth: expected {\"auth\": \"<token>\"} as the first message, "
                                                      "got a binary frame");
      sign_in(text);
    } else if (!ws_.got_text()) {
      state_->ws_bad_frames.fetch_add(1);
      enqueue(std::make_shared<const std::string>(
          error_frame("frame: expected a UTF-8 text frame holding a JSON object, got a binary frame of " +
                      std::to_string(bytes) + " bytes")));
    } else {
      std::string reply = answer(text);
      if (!reply.empty()) enqueue(std::make_shared<const std::string>(std::move(reply)));
    }
    do_read();
  }

  std::string answer(const std::string& text) {
    const nlohmann::json message = nlohmann::json::parse(text, nullptr, false);
    if (message.is_discarded() || !message.is_object()) {
      state_->ws_bad_frames.fetch_add(1);
      return error_frame("frame: expected a JSON object such as {\"type\":\"ping\"}, got " +
                         std::to_string(text.size()) + " bytes that are not one");
    }
    const auto type = message.find("type");
    if (type != message.end() && *type == "ping") return R"({"type":"pong"})";
    if (!state_->on_message) {
      return error_frame("type: expected \"ping\" (this server has no other message handler), got " +
                         (type == message.end() ? std::string("no type") : type->dump()));
    }
    try {
      return state_->on_message(text);
    } catch (const std::exception& e) {
      return error_frame(std::string("message handler failed: ") + e.what());
    } catch (...) {
      return error_frame("message handler failed: unknown exception");
    }
  }

  // A broadcast frame: first, once a second, whether the client is still signed in.
  void deliver(std::shared_ptr<const std::string> frame) {
    const auto now = std::chrono::steady_clock::now();
    if (!state_->auth.open() && now - last_checked_ >= std::chrono::seconds(1)) {
      last_checked_ = now;
      if (!state_->auth.still_valid(who_)) {
        enqueue(std::make_shared<const std::string>(error_frame("auth: token " + who_.token_id +
                                                                " was revoked or its session ended; sign in again")));
        return begin_close(websocket::close_code::policy_error, "signed out");
      }
    }
    enqueue(std::move(frame));
  }

  void enqueue(std::shared_ptr<const std::string> frame) {
    if (close_requested_ || closing_) return;  // closing: what is queued is sent, nothing new
    const std::size_t limit = std::max<std::size_t>(state_->options.max_ws_queue, 1);
    if (queue_.size() >= limit) {
      // Drop the oldest frame that is not being written; with only the in-flight
      // frame queued (limit 1) the new one is dropped instead.
      const auto oldest = writing_ ? std::next(queue_.begin()) : queue_.begin();
      state_->ws_frames_dropped.fetch_add(1);
      if (oldest == queue_.end()) return;
      queue_.erase(oldest);
    }
    queue_.push_back(std::move(frame));
    if (!writing_) do_write();
  }

  void do_write() {
    writing_ = true;
    write_started_ = std::chrono::steady_clock::now();
    if (!send_deadline_armed_) arm_send_deadline();
    ws_.text(true);
    ws_.async_write(net::buffer(*queue_.front()),
                    beast::bind_front_handler(&websocket_session::on_write, this->shared_from_this()));
  }

  void on_write(error_code ec, std::size_t) {
    writing_ = false;
    if (ec) {
      send_deadline_.cancel();
      queue_.clear();
      return;  // the pending read fails too, and the session ends
    }
    queue_.pop_front();
    state_->ws_frames_sent.fetch_add(1);
    if (!queue_.empty()) {
      do_write();
    } else if (close_requested_) {
      do_close();
    }
  }

  void begin_close(websocket::close_code code, const char* reason) {
    if (close_requested_) return;
    close_requested_ = true;
    close_reason_ = websocket::close_reason(code, reason);
    auth_deadline_.cancel();
    if (!writing_) {
      if (queue_.empty()) do_close();
      else do_write();
    }
  }

  void do_close() {
    closing_ = true;
    queue_.clear();
    ws_.async_close(close_reason_, beast::bind_front_handler(&websocket_session::on_close, this->shared_from_this()));
  }

  void on_close(error_code) { send_deadline_.cancel(); }

  // A client whose frame write does not complete within ws_send_timeout has filled
  // its socket buffers and is not reading (a frozen tab, a client that never reads):
  // its queue only drops frames, and its socket buffers hold megabytes. It is reset (RST,
  // not a close handshake, which it would not read either): the kernel frees its
  // buffers at once and the others are unaffected. One timer per session, re-armed
  // only while a write is in flight: not one timer operation per frame.
  void arm_send_deadline() {
    send_deadline_armed_ = true;
    send_deadline_.expires_at(write_started_ + state_->options.ws_send_timeout);
    send_deadline_.async_wait(beast::bind_front_handler(&websocket_session::on_send_deadline, this->shared_from_this()));
  }

  void on_send_deadline(error_code ec) {
    send_deadline_armed_ = false;
    if (ec || !writing_) return;  // cancelled, or the frame went out and nothing is in flight
    if (std::chrono::steady_clock::now() - write_started_ < state_->options.ws_send_timeout) return arm_send_deadline();
    state_->ws_slow_closed.fetch_add(1);
    close_requested_ = closing_ = true;  // nothing more is queued; the in-flight write fails and ends the session
    auto& socket = beast::get_lowest_layer(ws_).socket();
    error_code ignored;
    socket.set_option(net::socket_base::linger(true, 0), ignored);
    socket.close(ignored);
  }

  websocket::stream<Stream> ws_;
  beast::flat_buffer buffer_;
  std::shared_ptr<shared_state> state_;
  ws_place place_;
  caller who_;
  std::string peer_;
  net::steady_timer auth_deadline_;
  net::steady_timer send_deadline_;                        // ws_send_timeout of the write in flight
  std::chrono::steady_clock::time_point write_started_{};  // of the write in flight
  bool send_deadline_armed_ = false;
  std::chrono::steady_clock::time_point last_checked_{};
  std::deque<std::shared_ptr<const std::string>> queue_;  // front is in flight while writing_
  websocket::close_reason close_reason_;
  bool writing_ = false;
  bool close_requested_ = false;
  bool closing_ = false;
};

// ---------------------------------------------------------------------------
// http_session: one HTTP connection (keep-alive), until it upgrades to /ws.

// The authority of an Origin header ("http://127.0.0.1:8080" → "127.0.0.1:8080").
std::string_view origin_authority(std::string_view origin) {
  const std::size_t scheme_end = origin.find("://");
  if (scheme_end != std::string_view::npos) origin.remove_prefix(scheme_end + 3);
  const std::size_t slash = origin.find('/');
  return origin.substr(0, slash);
}

std::string joined(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

using header_list = std::vector<std::pair<std::string, std::string>>;

template <class Stream>
class http_session : public pooled_http_session, public std::enable_shared_from_this<http_session<Stream>> {
 public:
  http_session(tcp::socket&& socket, std::shared_ptr<shared_state> state, net::ip::address peer)
      : stream_(make_stream(std::move(socket), *state)), state_(std::move(state)), peer_(std::move(peer)),
        peer_text_(peer_.to_string()) {}

  // Leaves the pool, unless it was evicted or upgraded.
  ~http_session() override {
    if (id_ != 0) state_->pool.leave_http(id_);
  }

  // `admission` from connection_pool::admit_http: serve it, or answer its refusal.
  void run(connection_pool::admission admission) {
    id_ = admission.id;
    net::dispatch(stream_.get_executor(), beast::bind_front_handler(&http_session::start, this->shared_from_this(),
                                                                    std::move(admission.refusal)));
  }

  void evict() override {
    net::post(stream_.get_executor(), [self = this->shared_from_this()] { beast::get_lowest_layer(self->stream_).close(); });
  }

 private:
  static Stream make_stream(tcp::socket&& socket, shared_state& state) {
    if constexpr (is_tls<Stream>) return Stream(std::move(socket), *state.tls);
    else return Stream(std::move(socket));
  }

  void start(const std::string& refusal) {
    if constexpr (is_tls<Stream>) {
      // The handshake is part of the wait for a request header: header_timeout bounds it.
      beast::get_lowest_layer(stream_).expires_after(state_->options.header_timeout);
      stream_.async_handshake(net::ssl::stream_base::server,
                              [self = this->shared_from_this(), refusal](error_code ec) {
                                if (ec) return;  // not TLS, or too slow: closed without an answer
                                self->serve(refusal);
                              });
    } else {
      serve(refusal);
    }
  }

  void serve(const std::string& refusal) {
    if (id_ == 0) return send_error(http::status::service_unavailable, 11, refusal, false);
    do_read();
  }

  void do_read() {
    if (!state_->pool.mark_waiting(id_)) return;  // evicted
    parser_.emplace();
    parser_->body_limit(state_->options.max_body_bytes);
    parser_->header_limit(16 * 1024);
    // The whole header, however slowly it trickles in.
    beast::get_lowest_layer(stream_).expires_after(state_->options.header_timeout);
    http::async_read_header(stream_, buffer_, *parser_,
                            beast::bind_front_handler(&http_session::on_header, this->shared_from_this()));
  }

  // The header alone first, so that a body over the limit is refused before it is
  // sent, and a client that sends "Expect: 100-continue" (curl does, for bodies
  // over 1 KiB) is told to go on instead of waiting a second.
  void on_header(error_code ec, std::size_t bytes) {
    if (ec == beast::error::timeout && (buffer_.size() > 0 || parser_->got_some())) {
      state_->http_header_timeouts.fetch_add(1);
    }
    if (!ec && !state_->pool.mark_busy(id_)) return;  // evicted while its header arrived
    beast::get_lowest_layer(stream_).expires_after(state_->options.request_timeout);
    if (ec || parser_->is_done()) return on_read(ec, bytes);
    const auto& req = parser_->get();
    const auto expect = req.find(http::field::expect);
    if (expect != req.end() && beast::iequals(expect->value(), "100-continue")) {
      auto go_on = std::make_shared<http::response<http::empty_body>>(http::status::continue_, req.version());
      http::async_write(stream_, *go_on, [self = this->shared_from_this(), go_on](error_code write_ec, std::size_t) {
        if (write_ec) return;
        self->read_body();
      });
      return;
    }
    read_body();
  }

  void read_body() {
    http::async_read(stream_, buffer_, *parser_,
                     beast::bind_front_handler(&http_session::on_read, this->shared_from_this()));
  }

  static std::string_view header(const http::request<http::string_body>& req, http::field f) {
    const auto it = req.find(f);
    return it == req.end() ? std::string_view{} : std::string_view{it->value().data(), it->value().size()};
  }

  void on_read(error_code ec, std::size_t) {
    if (ec == http::error::end_of_stream) return do_close();
    if (ec == http::error::body_limit) {
      return send_error(http::status::payload_too_large, 11,
                        "body: expected at most " + std::to_string(state_->options.max_body_bytes) + " bytes",
                        false);
    }
    if (ec == http::error::header_limit) {
      return send_error(http::status::request_header_fields_too_large, 11,
                        "headers: expected at most 16384 bytes", false);
    }
    if (ec && ec.category() == error_code(http::error::bad_target).category()) {
      return send_error(http::status::bad_request, 11, "request: expected HTTP/1.1, got " + ec.message(), false);
    }
    if (ec) return;  // timeout, reset, ...: nothing to answer

    http::request<http::string_body>& req = parser_->get();
    const std::string_view target(req.target().data(), req.target().size());
    const std::string_view path = target.substr(0, target.find('?'));
    const bool to_ws = path == ws_path;
    const std::string method(req.method_string());
    const caller nobody{};

    // DNS rebinding: a page of another name that resolves to this server names
    // that name in its Host, which no entry of the allowlist matches.
    const std::string_view host = header(req, http::field::host);
    if (!host_allowed(host, state_->allowed_hosts, state_->port.load())) {
      state_->audit(method, std::string(path), 421, nobody, peer_text_);
      return send_error(http::status::misdirected_request, req.version(),
                        "host: expected one of " + joined(state_->allowed_hosts) + " (port " +
                            std::to_string(state_->port.load()) + "; --allowed-host adds names), got '" +
                            std::string(host) + "'",
                        false);
    }

    if (state_->options.same_origin_only && (websocket::is_upgrade(req) || !is_safe_method(req.method()))) {
      const std::string_view origin = header(req, http::field::origin);
      if (!origin.empty() && origin_authority(origin) != host) {
        state_->audit(method, std::string(path), 403, nobody, peer_text_);
        return send_error(http::status::forbidden, req.version(),
                          "origin: expected the server's own origin (" + std::string(host) + "), got '" +
                              std::string(origin) + "'",
                          false);
      }
    }

    const auto identified =
        state_->auth.identify(header(req, http::field::authorization), header(req, http::field::cookie), peer_text_);
    if (identified.status != 0) {
      state_->audit(method, std::string(path), identified.status, nobody, peer_text_);
      header_list extra;
      if (identified.status == 401) extra.emplace_back("WWW-Authenticate", "Bearer realm=\"relayrig\"");
      if (identified.retry_after_s > 0) extra.emplace_back("Retry-After", std::to_string(identified.retry_after_s));
      return send_error(static_cast<http::status>(identified.status), req.version(), identified.error,
                        req.keep_alive(), extra);
    }

    if (websocket::is_upgrade(req)) {
      if (!to_ws) {
        return send_error(http::status::not_found, req.version(),
                          "path: WebSocket upgrades are served at /ws, got " + std::string(path), false);
      }
      const std::string refusal = state_->pool.reserve_ws(peer_);
      if (!refusal.empty()) return send_error(http::status::service_unavailable, req.version(), refusal, false);
      ws_place place(state_, peer_);
      state_->pool.leave_http(std::exchange(id_, 0));  // never counts against HTTP capacity again
      beast::get_lowest_layer(stream_).expires_never();
      std::make_shared<websocket_session<Stream>>(std::move(stream_), state_, std::move(place), identified.who,
                                                  peer_text_)
          ->run(parser_->release());
      return;
    }
    if (to_ws) {
      return send_error(http::status::upgrade_required, req.version(),
                        "upgrade: expected a WebSocket upgrade request at /ws", req.keep_alive());
    }

    dispatched_reply out = state_->routes.dispatch(method, target, std::move(req.body()), peer_text_, identified.who);
    const int status = out.reply.status;
    if (!is_safe_method(req.method()) || status == 401 || status == 403 || status == 429)
      state_->audit(method, std::string(path), status, identified.who, peer_text_);
    auto res = std::make_shared<http::response<http::string_body>>(static_cast<http::status>(status), req.version());
    res->set(http::field::server, server_name);
    res->set(http::field::content_type, out.reply.content_type);
    res->set("X-Content-Type-Options", "nosniff");
    if (!out.allow.empty()) res->set(http::field::allow, out.allow);
    if (out.no_cache) res->set(http::field::cache_control, "no-cache");
    for (const auto& [name, value] : out.reply.headers) res->insert(name, value);
    res->keep_alive(req.keep_alive());
    if (out.head_only) {
      res->content_length(out.reply.body.size());
    } else {
      res->body() = std::move(out.reply.body);
      res->prepare_payload();
    }
    write(std::move(res));
  }

  static bool is_safe_method(http::verb method) {
    return method == http::verb::get || method == http::verb::head || method == http::verb::options;
  }

  void send_error(http::status status, unsigned version, const std::string& what, bool keep_alive,
                  const header_list& extra = {}) {
    auto res = std::make_shared<http::response<http::string_body>>(status, version);
    res->set(http::field::server, server_name);
    res->set(http::field::content_type, "application/json");
    for (const auto& [name, value] : extra) res->insert(name, value);
    res->keep_alive(keep_alive);
    res->body() = json_error(what);
    res->prepare_payload();
    write(std::move(res));
  }

  void write(std::shared_ptr<http::response<http::string_body>> res) {
    if (id_ != 0 && !state_->pool.mark_busy(id_)) return;  // evicted before it could answer (e.g. a 400)
    state_->count_reply(res->result_int());
    response_ = std::move(res);  // kept alive until the write completes
    beast::get_lowest_layer(stream_).expires_after(state_->options.request_timeout);
    http::async_write(stream_, *response_,
                      beast::bind_front_handler(&http_session::on_write, this->shared_from_this(),
                                                response_->keep_alive()));
  }

  void on_write(bool keep_alive, error_code ec, std::size_t) {
    response_.reset();
    if (ec) return;
    if (!keep_alive) return do_close();
    do_read();
  }

  void do_close() {
    if constexpr (is_tls<Stream>) {
      beast::get_lowest_layer(stream_).expires_after(state_->options.header_timeout);
      stream_.async_shutdown([self = this->shared_from_this()](error_code) {});  // then the socket closes
    } else {
      error_code ignored;
      stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
    }
  }

  Stream stream_;
  beast::flat_buffer buffer_;
  std::shared_ptr<shared_state> state_;
  net::ip::address peer_;
  std::string peer_text_;
  std::uint64_t id_ = 0;  // in connection_pool; 0 = refused, or no longer HTTP (upgraded)
  std::optional<http::request_parser<http::string_body>> parser_;
  std::shared_ptr<http::response<http::string_body>> response_;
};

// ---------------------------------------------------------------------------
// listener: accepts connections, each onto a strand of its own.
class listener : public std::enable_shared_from_this<listener> {
 public:
  listener(net::io_context& ioc, const std::shared_ptr<shared_state>& state)
      : ioc_(ioc), acceptor_(net::make_strand(ioc)), retry_(acceptor_.get_executor()), state_(state) {
    const server_options& o = state->options;
    const std::string where = o.address + ":" + std::to_string(o.port);
    error_code ec;
    const auto address = net::ip::make_address(o.address, ec);
    if (ec) throw std::runtime_error("web server: cannot bind " + where + ": address: expected an IP address, got '" +
                                     o.address + "'");
    const tcp::endpoint endpoint(address, o.port);
    auto check = [&](const char* step) {
      if (ec) throw std::runtime_error("web server: cannot bind " + where + ": " + step + ": " + ec.message());
    };
    acceptor_.open(endpoint.protocol(), ec);
    check("open");
    acceptor_.set_option(net::socket_base::reuse_address(true), ec);
    check("set reuse_address");
    acceptor_.bind(endpoint, ec);
    check("bind");
    acceptor_.listen(net::socket_base::max_listen_connections, ec);
    check("listen");
  }

  unsigned short port() const { return acceptor_.local_endpoint().port(); }

  void run() { net::dispatch(acceptor_.get_executor(), beast::bind_front_handler(&listener::do_accept, shared_from_this())); }

  void stop() {
    net::post(acceptor_.get_executor(), [self = shared_from_this()] {
      error_code ignored;
      self->acceptor_.close(ignored);
      self->retry_.cancel();
    });
  }

 private:
  void do_accept() {
    acceptor_.async_accept(net::make_strand(ioc_), beast::bind_front_handler(&listener::on_accept, shared_from_this()));
  }

  void on_accept(error_code ec, tcp::socket socket) {
    if (!acceptor_.is_open() || ec == net::error::operation_aborted) return;
    if (ec) {
      // E.g. out of file descriptors: retry shortly instead of spinning.
      retry_.expires_after(std::chrono::milliseconds(50));
      retry_.async_wait([self = shared_from_this()](error_code wait_ec) {
        if (!wait_ec) self->do_accept();
      });
      return;
    }
    error_code peer_ec;
    const tcp::endpoint peer = socket.remote_endpoint(peer_ec);
    // Live frames and small answers go out at once: with Nagle's algorithm a frame
    // written while the previous one is unacknowledged waits for the peer's delayed
    // ACK (40 ms on Linux), which was the p90 of the frames' lag under load.
    error_code ignored;
    socket.set_option(tcp::no_delay(true), ignored);
    if (!peer_ec) {  // else the peer is already gone: the socket closes here
      if (state_->tls) admit<http_session<tls_stream>>(std::move(socket), peer.address());
      else admit<http_session<plain_stream>>(std::move(socket), peer.address());
    }
    do_accept();
  }

  template <class Session>
  void admit(tcp::socket&& socket, const net::ip::address& peer) {
    auto session = std::make_shared<Session>(std::move(socket), state_, peer);
    auto admission = state_->pool.admit_http(peer, session);
    if (auto evicted = admission.evicted.lock()) evicted->evict();
    session->run(std::move(admission));
  }

  net::io_context& ioc_;
  tcp::acceptor acceptor_;
  net::steady_timer retry_;
  std::shared_ptr<shared_state> state_;
};

}  // namespace

// ---------------------------------------------------------------------------
namespace {

// A limit or timeout of 0 would refuse or close every client: a mistake, not a setting.
const server_options& checked(const server_options& o) {
  const auto require = [](bool ok, const char* field, const std::string& got) {
    if (!ok) throw std::invalid_argument(std::string("web server: ") + field + ": expected at least 1, got " + got);
  };
  require(o.max_http_connections > 0, "max_http_connections", std::to_string(o.max_http_connections));
  require(o.max_http_per_address > 0, "max_http_per_address", std::to_string(o.max_http_per_address));
  require(o.max_ws_clients > 0, "max_ws_clients", std::to_string(o.max_ws_clients));
  require(o.max_ws_per_address > 0, "max_ws_per_address", std::to_string(o.max_ws_per_address));
  require(o.header_timeout.count() > 0, "header_timeout [ms]", std::to_string(o.header_timeout.count()));
  require(o.request_timeout.count() > 0, "request_timeout [s]", std::to_string(o.request_timeout.count()));
  require(o.ws_send_timeout.count() > 0, "ws_send_timeout [ms]", std::to_string(o.ws_send_timeout.count()));
  require(o.auth.max_failed_logins > 0, "auth.max_failed_logins", std::to_string(o.auth.max_failed_logins));
  require(o.auth.max_sessions > 0, "auth.max_sessions", std::to_string(o.auth.max_sessions));
  // Anyone who reaches an open server may start a relay test on the rig: only loopback may be open.
  // (What is no IP address at all, start() refuses naming address:port.)
  error_code not_ip;
  net::ip::make_address(o.address, not_ip);
  if (o.auth.tokens_file.empty() && !not_ip && !is_loopback_address(o.address))
    throw std::invalid_argument("web server: address: expected a loopback address (127.0.0.1 or ::1) without a "
                                "tokens file, got '" + o.address + "'");
  if (o.tls_cert_file.empty() != o.tls_key_file.empty())
    throw std::invalid_argument(std::string("web server: ") + (o.tls_cert_file.empty() ? "tls_cert_file" : "tls_key_file") +
                                ": expected a certificate and its key together");
  return o;
}

}  // namespace

struct server::impl {
  explicit impl(server_options o) : state(std::make_shared<shared_state>(checked(o))) {
    state->routes.set_static_dir(state->options.static_dir);
    state->routes.add_session_routes(state->auth);
  }
  std::shared_ptr<shared_state> state;
  std::unique_ptr<net::io_context> ioc;
  std::shared_ptr<listener> acceptor;
  std::vector<std::thread> threads;
  unsigned short port = 0;
  std::mutex lifecycle;
  // Held shared by broadcast(), exclusively by stop() while it marks the server
  // stopping: no broadcast can then be posting into an io_context being destroyed.
  std::shared_mutex senders;
  bool started = false;
  bool stopped = false;
};

server::server(server_options options) : impl_(std::make_unique<impl>(std::move(options))) {}

server::~server() { stop(); }

void server::route(std::string method, std::string path, route_handler handler, std::optional<role> required) {
  std::lock_guard lock(impl_->lifecycle);
  if (impl_->started) throw std::logic_error("web server: route(" + method + " " + path + ") after start()");
  impl_->state->routes.add(std::move(method), std::move(path), std::move(handler), required);
}

void server::on_audit(std::function<void(const audit_record&)> sink) {
  std::lock_guard lock(impl_->lifecycle);
  if (impl_->started) throw std::logic_error("web server: on_audit() after start()");
  impl_->state->on_audit = std::move(sink);
}

void server::on_ws_message(std::function<std::string(const std::string&)> handler) {
  std::lock_guard lock(impl_->lifecycle);
  if (impl_->started) throw std::logic_error("web server: on_ws_message() after start()");
  impl_->state->on_message = std::move(handler);
}

void server::on_ws_connect(std::function<std::string()> greeting) {
  std::lock_guard lock(impl_->lifecycle);
  if (impl_->started) throw std::logic_error("web server: on_ws_connect() after start()");
  impl_->state->on_connect = std::move(greeting);
}

void server::start() {
  std::lock_guard lock(impl_->lifecycle);
  if (impl_->started) throw std::logic_error("web server: start() called twice");
  const std::size_t threads = std::max<std::size_t>(impl_->state->options.io_threads, 1);
  impl_->ioc = std::make_unique<net::io_context>(static_cast<int>(threads));
  impl_->acceptor = std::make_shared<listener>(*impl_->ioc, impl_->state);  // throws naming address:port
  impl_->port = impl_->acceptor->port();
  impl_->state->port.store(impl_->port);
  impl_->acceptor->run();
  impl_->started = true;
  for (std::size_t i = 0; i < threads; ++i) {
    impl_->threads.emplace_back([ioc = impl_->ioc.get()] { ioc->run(); });
  }
}

void server::stop() {
  std::lock_guard lock(impl_->lifecycle);
  if (!impl_->started || impl_->stopped) return;
  impl_->stopped = true;
  {
    std::unique_lock exclusive(impl_->senders);
    impl_->state->stopping.store(true);
  }
  impl_->acceptor->stop();
  for (const auto& weak : impl_->state->subscribers()) {
    if (auto session = weak.lock()) session->close();
  }
  // Give clients a moment to complete the closing handshake; a client that does
  // not read cannot hold the stop up longer than this.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(1);
  while (impl_->state->ws_clients.load() > 0 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  impl_->ioc->stop();
  for (auto& thread : impl_->threads) thread.join();
  impl_->threads.clear();
  impl_->acceptor.reset();
  impl_->ioc.reset();  // destroys the handlers still queued, and with them the sessions and sockets
}

unsigned short server::port() const { return impl_->port; }

void server::broadcast(std::string text) {
  std::shared_lock shared(impl_->senders);
  if (impl_->state->stopping.load()) return;
  const auto frame = std::make_shared<const std::string>(std::move(text));
  for (const auto& weak : impl_->state->subscribers()) {
    if (auto session = weak.lock()) session->send(frame);
  }
}

server::statistics server::stats() const {
  const shared_state& s = *impl_->state;
  statistics out;
  out.http_requests = s.http_requests.load();
  out.http_errors = s.http_errors.load();
  out.ws_clients = s.ws_clients.load();
  out.ws_frames_sent = s.ws_frames_sent.load();
  out.ws_frames_dropped = s.ws_frames_dropped.load();
  out.ws_bad_frames = s.ws_bad_frames.load();
  out.ws_slow_closed = s.ws_slow_closed.load();
  out.http_header_timeouts = s.http_header_timeouts.load();
  s.pool.fill(out);
  return out;
}

}  // namespace relayrig::web
