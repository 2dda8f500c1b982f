// bench_ws_load: the dashboard server under load (issue 11, "Load"), across real
// processes on loopback: plantsim (lockstep), `rig ctrl` and `rig serve --tokens`,
// with this program as up to a few hundred WebSocket clients and a REST client, all
// on Boost.Beast. Prints one JSON object (scripts/bench-ws-load.sh writes it to
// build/bench/ws_load.json). Must run inside a private network namespace
// (./rig.sh _in-private-net): the bus is UDP multicast, the HTTP traffic loopback.
//
//  1. a baseline campaign with no WebSocket client (the request of `rig demo`);
//  2. `--runs` more of the same request, each with `--clients` viewers signed in on
//     /ws and reading, and one more client that signs in and never reads (its
//     receive buffer 4 KiB): the lag of every broadcast frame the readers get during
//     the campaign, from the frame's own `t_wall_us` to its arrival (same clock,
//     same host), the frames each missed (gaps in `seq`), when the server reset the
//     client that never reads, and whether the campaign's identified points and
//     designs are those of the baseline;
//  3. GET /api/runs with a viewer's token over `--api-connections` keep-alive
//     connections for `--api-seconds`: requests per second and their latency.
//
// Every wait is bounded (a campaign 120 s, the reset 30 s, the API phase by time and
// count); the processes it starts are stopped on every way out.
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include "realtime/clock.hpp"
#include "support/child_process.hpp"
#include "web/tokens.hpp"

namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using json = nlohmann::json;
using namespace std::chrono_literals;
using steady = std::chrono::steady_clock;
using relayrig::testing::child_process;

struct options {
  int clients = 100;
  int runs = 3;
  int client_threads = 1;
  int api_connections = 4;
  double api_seconds = 3.0;
  std::string preset = "seed1-first-order";
};

int int_flag(const std::string& name, const std::string& value, int lo, int hi) {
  std::size_t used = 0;
  int v = 0;
  try {
    v = std::stoi(value, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != value.size() || v < lo || v > hi)
    throw std::invalid_argument(name + ": expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                                "], got '" + value + "'");
  return v;
}

options parse(int argc, char** argv) {
  options o;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (i + 1 >= argc) throw std::invalid_argument(flag + ": expected a value");
    const std::string value = argv[++i];
    if (flag == "--clients") o.clients = int_flag(flag, value, 1, 1000);
    else if (flag == "--runs") o.runs = int_flag(flag, value, 1, 20);
    else if (flag == "--client-threads") o.client_threads = int_flag(flag, value, 1, 8);
    else if (flag == "--api-connections") o.api_connections = int_flag(flag, value, 1, 16);
    else if (flag == "--api-seconds") o.api_seconds = int_flag(flag, value, 1, 60);
    else if (flag == "--preset") o.preset = value;
    else throw std::invalid_argument("flag: expected --clients, --runs, --client-threads, --api-connections, "
                                     "--api-seconds or --preset, got '" + flag + "'");
  }
  return o;
}

// p in [0, 1] of sorted values (nearest rank); 0 for none.
template <class T>
double quantile(const std::vector<T>& sorted, double p) {
  if (sorted.empty()) return 0.0;
  const auto rank = static_cast<std::size_t>(std::ceil(p * static_cast<double>(sorted.size())));
  return static_cast<double>(sorted[std::min(sorted.size() - 1, rank == 0 ? 0 : rank - 1)]);
}

double round_to(double v, double step) { return std::round(v / step) / std::round(1.0 / step); }  // 0.41, not 0.41000000000000003

// ---------------------------------------------------------------------------
// One keep-alive HTTP connection (synchronous; reconnects once if the server has
// closed an idle one).
class http_connection {
 public:
  http_connection(unsigned short port, std::string token) : port_(port), token_(std::move(token)) {}

  struct answer {
    int status = 0;
    std::string body;
  };
  answer request(http::verb method, const std::string& target, const std::string& body = "") {
    for (int attempt = 0;; ++attempt) {
      try {
        if (!connected_) connect();
        http::request<http::string_body> req{method, target, 11};
        req.set(http::field::host, "127.0.0.1:" + std::to_string(port_));
        req.set(http::field::authorization, "Bearer " + token_);
        req.keep_alive(true);
        if (!body.empty()) {
          req.set(http::field::content_type, "application/json");
          req.body() = body;
        }
        req.prepare_payload();
        stream_->expires_after(10s);
        http::write(*stream_, req);
        http::response<http::string_body> res;
        http::read(*stream_, buffer_, res);
        if (!res.keep_alive()) connected_ = false;
        return {static_cast<int>(res.result_int()), res.body()};
      } catch (const std::exception&) {
        connected_ = false;
        if (attempt >= 1) throw;
      }
    }
  }

 private:
  void connect() {
    stream_.emplace(ioc_);
    buffer_.clear();
    stream_->expires_after(5s);
    stream_->connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port_));
    stream_->socket().set_option(tcp::no_delay(true));
    connected_ = true;
  }
  unsigned short port_;
  std::string token_;
  net::io_context ioc_;
  std::optional<beast::tcp_stream> stream_;
  beast::flat_buffer buffer_;
  bool connected_ = false;
};

// ---------------------------------------------------------------------------
// A /ws viewer that reads every frame and keeps the lag of the broadcast ones.
struct frame_tally {
  std::vector<std::int64_t> lag_us;  // [us] arrival minus t_wall_us, of frames while recording
  std::uint64_t frames = 0;          // broadcast frames while recording
  std::uint64_t missed = 0;          // gaps in seq while recording
  std::uint64_t scope_frames = 0;
};

class ws_reader : public std::enable_shared_from_this<ws_reader> {
 public:
  ws_reader(net::io_context& ioc, unsigned short port, std::string token, const std::atomic<bool>& recording)
      : ws_(net::make_strand(ioc)), port_(port), token_(std::move(token)), recording_(recording) {
    tally_.lag_us.reserve(1 << 16);
  }

  void start() {
    auto& tcp_layer = beast::get_lowest_layer(ws_);
    tcp_layer.expires_after(10s);
    tcp_layer.async_connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port_),
                            beast::bind_front_handler(&ws_reader::on_connect, shared_from_this()));
  }
  bool signed_in() const { return signed_in_.load(); }
  bool failed() const { return failed_.load(); }
  std::string failure() const {
    std::lock_guard lock(mutex_);
    return failure_;
  }
  // After the recording: what it saw (on the reader's strand, so taken under the lock).
  frame_tally take() {
    std::lock_guard lock(mutex_);
    frame_tally out = std::move(tally_);
    tally_ = {};
    tally_.lag_us.reserve(1 << 16);
    return out;
  }
  void close() {
    net::post(ws_.get_executor(), [self = shared_from_this()] {
      if (!self->open_) return;
      self->ws_.async_close(websocket::close_code::normal, [self](beast::error_code) {});
    });
  }

 private:
  void fail(const std::string& where, beast::error_code ec) {
    open_ = false;
    std::lock_guard lock(mutex_);
    if (!failed_.exchange(true)) failure_ = where + ": " + ec.message();
  }
  void on_connect(beast::error_code ec) {
    if (ec) return fail("connect", ec);
    beast::get_lowest_layer(ws_).socket().set_option(tcp::no_delay(true));
    beast::get_lowest_layer(ws_).expires_never();
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::client));
    ws_.read_message_max(1 << 20);
    ws_.async_handshake("127.0.0.1:" + std::to_string(port_), "/ws",
                        beast::bind_front_handler(&ws_reader::on_handshake, shared_from_this()));
  }
  void on_handshake(beast::error_code ec) {
    if (ec) return fail("handshake", ec);
    open_ = true;
    auth_ = json{{"auth", token_}}.dump();  // the first message signs in (never a token in the URL)
    ws_.async_write(net::buffer(auth_), beast::bind_front_handler(&ws_reader::on_auth_sent, shared_from_this()));
  }
  void on_auth_sent(beast::error_code ec, std::size_t) {
    if (ec) return fail("sign-in", ec);
    do_read();
  }
  void do_read() { ws_.async_read(buffer_, beast::bind_front_handler(&ws_reader::on_read, shared_from_this())); }

  // The stamp's keys are top-level and, the server's JSON keys being sorted, after
  // every nested object or array but `units` (strings only): the last occurrence of
  // each is the frame's own.
  static std::optional<std::int64_t> field_after(std::string_view text, std::string_view key) {
    const std::size_t at = text.rfind(key);
    if (at == std::string_view::npos) return std::nullopt;
    const char* p = text.data() + at + key.size();
    const char* end = text.data() + text.size();
    std::int64_t v = 0;
    bool any = false;
    for (; p < end && *p >= '0' && *p <= '9'; ++p, any = true) v = v * 10 + (*p - '0');
    return any ? std::optional<std::int64_t>(v) : std::nullopt;
  }

  void on_read(beast::error_code ec, std::size_t) {
    if (ec) {
      if (ec != websocket::error::closed) fail("read", ec);
      open_ = false;
      return;
    }
    const std::int64_t now_us = relayrig::realtime::wall_utime();
    const auto data = buffer_.cdata();
    const std::string_view text(static_cast<const char*>(data.data()), data.size());
    if (!signed_in_.load()) {
      if (text.find("\"type\":\"auth\"") == std::string_view::npos) {
        fail("sign-in", beast::error_code{});
        std::lock_guard lock(mutex_);
        failure_ = "sign-in: expected {\"type\":\"auth\",...}, got " + std::string(text.substr(0, 200));
        return;
      }
      signed_in_ = true;
    } else if (const auto seq = field_after(text, "\"seq\":")) {
      const auto stamp_us = field_after(text, "\"t_wall_us\":");
      // A sample of frames is parsed in full: the quick scan must read what the JSON says.
      if ((++seen_ & 1023) == 1) check_scan(text, *seq, stamp_us);
      std::lock_guard lock(mutex_);
      if (recording_.load() && stamp_us) {
        ++tally_.frames;
        tally_.lag_us.push_back(now_us - *stamp_us);
        if (last_seq_ > 0 && *seq > last_seq_ + 1) tally_.missed += static_cast<std::uint64_t>(*seq - last_seq_ - 1);
        if (text.find("\"type\":\"scope\"") != std::string_view::npos) ++tally_.scope_frames;
      }
      last_seq_ = *seq;
    }
    buffer_.consume(buffer_.size());
    do_read();
  }

  void check_scan(std::string_view text, std::int64_t seq, std::optional<std::int64_t> stamp_us) {
    const json f = json::parse(text, nullptr, false);
    if (!f.is_object() || f.value("seq", std::int64_t{-1}) != seq || !stamp_us ||
        f.value("t_wall_us", std::int64_t{-1}) != *stamp_us) {
      std::lock_guard lock(mutex_);
      if (!failed_.exchange(true)) failure_ = "scan: seq/t_wall_us not read as the JSON has them: " + std::string(text.substr(0, 300));
    }
  }

  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  unsigned short port_;
  std::string token_;
  std::string auth_;
  const std::atomic<bool>& recording_;
  std::atomic<bool> signed_in_{false}, failed_{false};
  bool open_ = false;  // on the strand
  std::uint64_t seen_ = 0;
  std::int64_t last_seq_ = 0;
  mutable std::mutex mutex_;
  frame_tally tally_;
  std::string failure_;
};

// A /ws client that signs in and then never reads: a 4 KiB receive buffer, so the
// server's writes to it stall as soon as its socket buffers are full. Whether the
// server has reset it is read off the socket without reading (poll).
class never_reader {
 public:
  never_reader(unsigned short port, const std::string& token) : ws_(ioc_) {
    auto& s = beast::get_lowest_layer(ws_);
    s.socket().open(tcp::v4());
    s.socket().set_option(net::socket_base::receive_buffer_size(4096));
    s.expires_after(10s);
    s.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
    s.expires_never();
    ws_.handshake("127.0.0.1:" + std::to_string(port), "/ws");
    ws_.write(net::buffer(json{{"auth", token}}.dump()));
  }
  // The server has reset (or closed) the connection.
  bool closed_by_server() {
    pollfd p{beast::get_lowest_layer(ws_).socket().native_handle(), POLLRDHUP, 0};
    return ::poll(&p, 1, 0) == 1 && (p.revents & (POLLHUP | POLLERR | POLLRDHUP)) != 0;
  }

 private:
  net::io_context ioc_;
  websocket::stream<beast::tcp_stream> ws_;
};

// ---------------------------------------------------------------------------
struct rig_under_test {
  std::string dir;
  std::string rig_id = relayrig::testing::unique_rig_id("wsload");
  std::string url = relayrig::testing::test_lcm_url();
  unsigned short port = static_cast<unsigned short>(30000 + (::getpid() + 11) % 20000);
  relayrig::web::added_token viewer, operator_;
  std::vector<std::unique_ptr<child_process>> children;

  rig_under_test(const options& o) {
    dir = (std::filesystem::temp_directory_path() / ("relayrig_wsload_" + std::to_string(::getpid()))).string();
    std::filesystem::create_directories(dir);
    viewer = relayrig::web::add_token(dir + "/tokens.json", relayrig::web::role::viewer);
    operator_ = relayrig::web::add_token(dir + "/tokens.json", relayrig::web::role::operator_);
    const std::string ws_limit = std::to_string(o.clients + 8);
    children.push_back(std::make_unique<child_process>(std::vector<std::string>{
        RELAYRIG_PLANTSIM, "run", "--preset", o.preset, "--rig-id", rig_id, "--mode", "lockstep", "--lcm-url", url}));
    children.push_back(std::make_unique<child_process>(
        std::vector<std::string>{RELAYRIG_RIG, "ctrl", "--rig-id", rig_id, "--lcm-url", url}));
    children.push_back(std::make_unique<child_process>(std::vector<std::string>{
        RELAYRIG_RIG, "serve", "--port", std::to_string(port), "--tokens", dir + "/tokens.json", "--store",
        dir + "/runs.sqlite", "--lcm-url", url, "--max-ws-clients", ws_limit, "--max-ws-per-address", ws_limit}));
  }
  ~rig_under_test() {
    // The server first (it stops its campaigns), then the rig: SIGTERM, bounded.
    for (auto it = children.rbegin(); it != children.rend(); ++it) {
      (*it)->terminate();
      (*it)->wait(5000ms);
    }
    std::error_code ignored;
    std::filesystem::remove_all(dir, ignored);
  }
};

// The dashboard has heard the plant (POST /api/campaigns checks a request against it).
void wait_for_rig(http_connection& api, const rig_under_test& rig) {
  const auto deadline = steady::now() + 30s;
  std::string last;
  while (steady::now() < deadline) {
    try {
      const auto r = api.request(http::verb::get, "/api/rigs");
      last = r.body;
      const json rigs = json::parse(r.body, nullptr, false);
      if (rigs.is_object())
        for (const auto& peer : rigs.value("rigs", json::array()))
          if (peer.value("rig_id", "") == rig.rig_id && peer.contains("plant")) return;
    } catch (const std::exception& e) {
      last = e.what();
    }
    std::this_thread::sleep_for(200ms);
  }
  throw std::runtime_error("the dashboard did not hear the rig within 30 s: " + last);
}

struct campaign_result {
  std::int64_t run_id = 0;
  std::string status;
  double duration_s = 0.0;  // from the POST to the run's end as the poll saw it
  json details;
};

// POSTs the request and polls GET /api/runs (every 100 ms) until its run has ended;
// `each_poll` runs at every poll.
template <class Poll>
campaign_result run_campaign(http_connection& api, const json& request, Poll&& each_poll) {
  const auto started = steady::now();
  const auto accepted = api.request(http::verb::post, "/api/campaigns", request.dump());
  if (accepted.status != 202) throw std::runtime_error("POST /api/campaigns: expected 202, got " +
                                                        std::to_string(accepted.status) + " " + accepted.body);
  const std::string campaign_id = json::parse(accepted.body).at("campaign_id");
  campaign_result out;
  const auto deadline = started + 120s;
  while (steady::now() < deadline) {
    each_poll();
    const json runs = json::parse(api.request(http::verb::get, "/api/runs?limit=20").body);
    for (const auto& run : runs.at("runs")) {
      if (run.value("campaign_id", "") != campaign_id) continue;
      out.run_id = run.at("id").get<std::int64_t>();
      out.status = run.value("status", "");
    }
    if (out.run_id != 0 && out.status != "running") break;
    std::this_thread::sleep_for(100ms);
  }
  out.duration_s = std::chrono::duration<double>(steady::now() - started).count();
  if (out.run_id == 0 || out.status == "running")
    throw std::runtime_error("campaign " + campaign_id + " did not end within 120 s");
  out.details = json::parse(api.request(http::verb::get, "/api/runs/" + std::to_string(out.run_id)).body);
  return out;
}

// The paths at which two runs' points differ. What the campaign identified and
// designed is compared whole; nothing is left out but keys that name wall-clock time.
void differences(const json& a, const json& b, const std::string& at, std::vector<std::string>& out) {
  if (out.size() >= 20) return;
  if (a.is_object() && b.is_object()) {
    for (const auto& [key, value] : a.items()) {
      if (key.find("utc") != std::string::npos || key.find("wall") != std::string::npos) continue;
      if (!b.contains(key)) out.push_back(at + "." + key + " (absent in the loaded run)");
      else differences(value, b.at(key), at + "." + key, out);
    }
    for (const auto& [key, value] : b.items())
      if (!a.contains(key) && key.find("utc") == std::string::npos && key.find("wall") == std::string::npos)
        out.push_back(at + "." + key + " (only in the loaded run)");
  } else if (a.is_array() && b.is_array()) {
    if (a.size() != b.size()) {
      out.push_back(at + " (" + std::to_string(a.size()) + " vs " + std::to_string(b.size()) + " elements)");
      return;
    }
    for (std::size_t i = 0; i < a.size(); ++i) differences(a[i], b[i], at + "[" + std::to_string(i) + "]", out);
  } else if (a != b) {
    out.push_back(at + " (" + a.dump().substr(0, 40) + " vs " + b.dump().substr(0, 40) + ")");
  }
}

std::size_t count_designs(const json& points) {
  std::size_t n = 0;
  for (const auto& p : points) n += p.value("designs", json::array()).size();
  return n;
}

json loaded_run(const options& o, const rig_under_test& rig, http_connection& api, const json& request,
                const campaign_result& baseline) {
  std::atomic<bool> recording{false};
  net::io_context ioc;
  std::vector<std::shared_ptr<ws_reader>> readers;
  for (int i = 0; i < o.clients; ++i)
    readers.push_back(std::make_shared<ws_reader>(ioc, rig.port, rig.viewer.token, recording));
  auto work = net::make_work_guard(ioc);
  std::vector<std::thread> threads;
  for (int i = 0; i < o.client_threads; ++i) threads.emplace_back([&ioc] { ioc.run(); });
  struct joiner {
    net::io_context& ioc;
    std::vector<std::thread>& threads;
    decltype(work)& guard;
    ~joiner() {
      guard.reset();
      ioc.stop();
      for (auto& t : threads) t.join();
    }
  } join_on_exit{ioc, threads, work};

  // In groups of 8: until it has upgraded, a client is an HTTP connection, and the
  // server keeps at most 16 of those per address (docs/web.md, "Limits"), pushing
  // the oldest waiting one out for a new one.
  const auto sign_in_deadline = steady::now() + 30s;
  for (std::size_t first = 0; first < readers.size(); first += 8) {
    const std::size_t last = std::min(readers.size(), first + 8);
    for (std::size_t i = first; i < last; ++i) readers[i]->start();
    auto group_done = [&] {
      return std::all_of(readers.begin() + static_cast<std::ptrdiff_t>(first),
                         readers.begin() + static_cast<std::ptrdiff_t>(last),
                         [](const auto& r) { return r->signed_in() || r->failed(); });
    };
    while (!group_done() && steady::now() < sign_in_deadline) std::this_thread::sleep_for(5ms);
  }
  for (const auto& r : readers)
    if (!r->signed_in()) throw std::runtime_error("a /ws client did not sign in within 30 s: " + r->failure());
  never_reader stalled(rig.port, rig.viewer.token);

  recording = true;
  const auto started = steady::now();
  std::optional<double> reset_after_s;
  auto watch_stalled = [&] {
    if (!reset_after_s && stalled.closed_by_server())
      reset_after_s = std::chrono::duration<double>(steady::now() - started).count();
  };
  const campaign_result run = run_campaign(api, request, watch_stalled);
  recording = false;
  // Its reset may come after the campaign: the write in flight stays stalled (bounded).
  const auto reset_deadline = steady::now() + 30s;
  while (!reset_after_s && steady::now() < reset_deadline) {
    watch_stalled();
    std::this_thread::sleep_for(50ms);
  }

  std::vector<std::int64_t> lags;
  std::vector<std::uint64_t> frames_per_client, missed_per_client;
  std::uint64_t scope_frames = 0, failed = 0;
  std::string failure;
  for (const auto& r : readers) {
    if (r->failed()) {
      ++failed;
      failure = r->failure();
    }
    frame_tally t = r->take();
    lags.insert(lags.end(), t.lag_us.begin(), t.lag_us.end());
    frames_per_client.push_back(t.frames);
    missed_per_client.push_back(t.missed);
    scope_frames += t.scope_frames;
    r->close();
  }
  std::sort(lags.begin(), lags.end());
  std::sort(frames_per_client.begin(), frames_per_client.end());
  std::sort(missed_per_client.begin(), missed_per_client.end());
  std::vector<std::string> diffs;
  differences(baseline.details.at("points"), run.details.at("points"), "points", diffs);
  std::this_thread::sleep_for(200ms);  // the close handshakes

  json out{{"status", run.status},
           {"campaign_s", round_to(run.duration_s, 0.01)},
           {"frames", lags.size()},
           {"scope_frames", scope_frames},
           {"frames_per_client", {{"min", frames_per_client.front()}, {"median", quantile(frames_per_client, 0.5)},
                                  {"max", frames_per_client.back()}}},
           {"missed_per_client", {{"median", quantile(missed_per_client, 0.5)}, {"max", missed_per_client.back()}}},
           {"lag_ms", {{"p50", round_to(quantile(lags, 0.50) / 1000.0, 0.01)},
                       {"p90", round_to(quantile(lags, 0.90) / 1000.0, 0.01)},
                       {"p99", round_to(quantile(lags, 0.99) / 1000.0, 0.01)},
                       {"max", round_to(lags.empty() ? 0.0 : lags.back() / 1000.0, 0.01)}}},
           {"client_failures", failed},
           {"never_reading_client_reset", reset_after_s.has_value()},
           {"never_reading_client_reset_after_s", reset_after_s ? json(round_to(*reset_after_s, 0.01)) : json(nullptr)},
           {"points_identical_to_baseline", diffs.empty()},
           {"points", run.details.at("points").size()},
           {"designs", count_designs(run.details.at("points"))}};
  if (!diffs.empty()) out["differences"] = diffs;
  if (failed > 0) out["client_failure"] = failure;
  return out;
}

// GET /api/runs over keep-alive connections, one thread each, for `seconds` (and at
// most 200,000 requests each).
json api_rate(const options& o, const rig_under_test& rig) {
  std::vector<std::vector<std::int64_t>> latencies(static_cast<std::size_t>(o.api_connections));
  std::vector<std::uint64_t> errors(latencies.size(), 0);
  std::vector<std::thread> threads;
  const auto started = steady::now();
  const auto until = started + std::chrono::duration_cast<steady::duration>(std::chrono::duration<double>(o.api_seconds));
  for (std::size_t c = 0; c < latencies.size(); ++c) {
    threads.emplace_back([&, c] {
      http_connection api(rig.port, rig.viewer.token);
      latencies[c].reserve(200000);
      for (int n = 0; n < 200000 && steady::now() < until; ++n) {
        const auto t0 = steady::now();
        try {
          if (api.request(http::verb::get, "/api/runs").status != 200) ++errors[c];
        } catch (const std::exception&) {
          ++errors[c];
        }
        latencies[c].push_back(std::chrono::duration_cast<std::chrono::microseconds>(steady::now() - t0).count());
      }
    });
  }
  for (auto& t : threads) t.join();
  const double elapsed = std::chrono::duration<double>(steady::now() - started).count();
  std::vector<std::int64_t> all;
  std::uint64_t failed = 0;
  for (std::size_t c = 0; c < latencies.size(); ++c) {
    all.insert(all.end(), latencies[c].begin(), latencies[c].end());
    failed += errors[c];
  }
  std::sort(all.begin(), all.end());
  return {{"route", "GET /api/runs"},
          {"connections", o.api_connections},
          {"requests", all.size()},
          {"errors", failed},
          {"seconds", round_to(elapsed, 0.01)},
          {"requests_per_s", std::round(static_cast<double>(all.size()) / elapsed)},
          {"latency_ms", {{"p50", round_to(quantile(all, 0.5) / 1000.0, 0.001)},
                          {"p99", round_to(quantile(all, 0.99) / 1000.0, 0.001)}}}};
}

}  // namespace

int main(int argc, char** argv) {
  options o;
  try {
    o = parse(argc, argv);
  } catch (const std::invalid_argument& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  }
  try {
    rig_under_test rig(o);
    http_connection api(rig.port, rig.operator_.token);
    wait_for_rig(api, rig);
    // The request of `rig demo` (rig/cli/dashboard_commands.cpp): 5 delays x 3 phase margins, validated.
    const json request{{"rig_id", rig.rig_id}, {"delays_samples", {1, 3, 5, 7, 9}}, {"phase_margins_deg", {60, 45, 30}}};
    std::cerr << "bench_ws_load: baseline campaign, no WebSocket client\n";
    const campaign_result baseline = run_campaign(api, request, [] {});
    if (baseline.status != "finished") throw std::runtime_error("the baseline campaign " + baseline.status);
    json runs = json::array();
    for (int i = 0; i < o.runs; ++i) {
      std::cerr << "bench_ws_load: campaign " << i + 1 << " of " << o.runs << " with " << o.clients
                << " WebSocket clients and one that never reads\n";
      runs.push_back(loaded_run(o, rig, api, request, baseline));
      std::cerr << "  " << runs.back().dump() << "\n";
    }
    std::cerr << "bench_ws_load: GET /api/runs for " << o.api_seconds << " s\n";
    const json api_result = api_rate(o, rig);

    std::vector<double> p50, p99;
    bool identical = true, all_reset = true;
    for (const auto& r : runs) {
      p50.push_back(r["lag_ms"]["p50"]);
      p99.push_back(r["lag_ms"]["p99"]);
      identical = identical && r["points_identical_to_baseline"].get<bool>();
      all_reset = all_reset && r["never_reading_client_reset"].get<bool>();
    }
    std::sort(p50.begin(), p50.end());
    std::sort(p99.begin(), p99.end());
    char load[64] = "";
    if (FILE* f = std::fopen("/proc/loadavg", "r")) {
      if (!std::fgets(load, sizeof load, f)) load[0] = '\0';
      std::fclose(f);
    }
    const double median_p99 = p99[p99.size() / 2];
    const json out{{"clients", o.clients},
                   {"client_threads", o.client_threads},
                   {"preset", o.preset},
                   {"request", request},
                   {"baseline", {{"status", baseline.status}, {"campaign_s", round_to(baseline.duration_s, 0.01)},
                                 {"points", baseline.details.at("points").size()},
                                 {"designs", count_designs(baseline.details.at("points"))}}},
                   {"loaded_runs", runs},
                   {"lag_ms_median_of_runs", {{"p50", p50[p50.size() / 2]}, {"p99", median_p99}}},
                   {"goal_p99_ms", 50},
                   {"goal_met", median_p99 <= 50.0},
                   {"points_identical_to_baseline", identical},
                   {"never_reading_client_reset_every_run", all_reset},
                   {"api", api_result},
                   {"loadavg_at_end", std::string(load, std::strcspn(load, "\n"))}};
    std::cout << out.dump(2) << std::endl;
    return identical && all_reset ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "error: bench_ws_load: " << e.what() << "\n";
    return 1;
  }
}
