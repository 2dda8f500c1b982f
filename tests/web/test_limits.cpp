// relayrig_web's connection limits and header timeout (server.hpp, "Limits"): the
// real server on 127.0.0.1 and plain sockets that hold WebSocket places, half-open
// requests and requests in flight. Every client here is 127.0.0.1, so the tests
// that exercise the pool limits lift the per-address ones above them.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <algorithm>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "web/server.hpp"
#include "web/socket_client.hpp"

namespace relayrig::web {
namespace {

using namespace std::chrono_literals;
using json = nlohmann::json;
using test::eventually;
using test::http_exchange;
using test::tcp_client;
using test::ws_client;

// Both ends of every connection live in this process: raise the soft limit on open
// files to `fds` if it is lower (the hard limit allowing).
void ensure_open_files(rlim_t fds) {
  rlimit limit{};
  ASSERT_EQ(::getrlimit(RLIMIT_NOFILE, &limit), 0);
  if (limit.rlim_cur >= fds) return;
  limit.rlim_cur = std::min(fds, limit.rlim_max);
  ASSERT_EQ(::setrlimit(RLIMIT_NOFILE, &limit), 0);
  ASSERT_GE(limit.rlim_cur, fds) << "the hard limit on open files (ulimit -Hn) is below " << fds;
}

std::unique_ptr<server> start_server(server_options options) {
  options.port = 0;
  auto s = std::make_unique<server>(options);
  s->route("GET", "/x", [](const http_request&) { return http_reply{200, R"({"ok":true})"}; });
  s->route("POST", "/x", [](const http_request& r) { return http_reply{201, json{{"body", r.body}}.dump()}; });
  s->start();
  return s;
}

// Pool limits bind, not the per-address ones (every test client is 127.0.0.1).
server_options pool_limits(std::size_t http_connections, std::size_t ws_clients) {
  server_options o;
  o.max_http_connections = http_connections;
  o.max_http_per_address = http_connections + 1;
  o.max_ws_clients = ws_clients;
  o.max_ws_per_address = ws_clients + 1;
  return o;
}

// A socket that has sent half a request header and then nothing (slowloris).
constexpr const char* half_request = "GET /x HTTP/1.1\r\nHost: 127.0.0.1\r\nUser-Ag";
constexpr const char* rest_of_request = "ent: test\r\n\r\n";
std::unique_ptr<tcp_client> half_open(unsigned short port) {
  auto client = std::make_unique<tcp_client>(port);
  client->send_all(half_request);
  return client;
}

// A connection with a complete request header and its body still to come: busy.
// The 100 Continue shows that the server has read the header.
std::unique_ptr<tcp_client> busy(unsigned short port) {
  auto client = std::make_unique<tcp_client>(port);
  client->send_all("POST /x HTTP/1.1\r\nHost: 127.0.0.1\r\nExpect: 100-continue\r\nContent-Length: 2\r\n\r\n");
  EXPECT_TRUE(client->fill_until("\r\n\r\n", 5000ms));
  EXPECT_EQ(client->buffer().rfind("HTTP/1.1 100", 0), 0u) << client->buffer();
  client->take(client->buffer().find("\r\n\r\n") + 4);
  return client;
}

std::string error_of(const test::http_response& r) { return json::parse(r.body).value("error", ""); }

TEST(server_limits, NewRequestIsServedWhileWebSocketClientsAndHalfOpenSocketsOverfillBothPools) {
  ensure_open_files(1024);
  constexpr std::size_t pool = 64;
  constexpr std::size_t held = 70;
  auto s = start_server(pool_limits(pool, pool));
  const unsigned short port = s->port();

  std::vector<std::unique_ptr<ws_client>> ws;
  for (std::size_t i = 0; i < held; ++i) ws.push_back(std::make_unique<ws_client>(port));
  for (std::size_t i = 0; i < held; ++i) {
    if (i < pool) {
      EXPECT_TRUE(ws[i]->upgraded()) << i << ": " << ws[i]->handshake();
      continue;
    }
    EXPECT_EQ(ws[i]->handshake().rfind("HTTP/1.1 503", 0), 0u) << i << ": " << ws[i]->handshake();
    ASSERT_TRUE(ws[i]->tcp().fill_until("}", 2000ms)) << i;
    EXPECT_NE(json::parse(ws[i]->tcp().buffer())["error"].get<std::string>().find("at most 64 WebSocket clients"),
              std::string::npos)
        << ws[i]->tcp().buffer();
  }
  ASSERT_TRUE(eventually([&] { return s->stats().ws_clients == pool; })) << s->stats().ws_clients;
  // The refused upgrades have left the HTTP pool: from here on it counts only the half-open sockets.
  ASSERT_TRUE(eventually([&] { return s->stats().http_connections == 0; })) << s->stats().http_connections;

  std::vector<std::unique_ptr<tcp_client>> half;
  for (std::size_t i = 0; i < held; ++i) half.push_back(half_open(port));
  // All accepted: the pool is full, the oldest held - pool were pushed out by newer ones.
  ASSERT_TRUE(eventually([&] { return s->stats().http_evicted == held - pool; })) << s->stats().http_evicted;
  EXPECT_EQ(s->stats().http_connections, pool);

  // A new request still finds room (read_response waits at most 5 s: a correctness
  // bound, far below the 30 s request timeout that used to free the pool).
  const auto r = http_exchange(port, "GET", "/x");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(s->stats().http_evicted, held - pool + 1);
  EXPECT_EQ(s->stats().http_refused, 0u);

  // The oldest half-open sockets were the ones closed, without an answer.
  for (std::size_t i = 0; i <= held - pool; ++i) {
    EXPECT_TRUE(half[i]->closed_within(2000ms)) << i;
    EXPECT_EQ(half[i]->buffer(), "") << i;
  }
  // The clients within the limit still get broadcasts.
  s->broadcast(R"({"type":"status","step":7})");
  for (std::size_t i = 0; i < pool; ++i) {
    const auto text = ws[i]->receive_text();
    ASSERT_TRUE(text) << i;
    EXPECT_EQ(json::parse(*text)["step"], 7);
  }
  const auto stats = s->stats();
  EXPECT_EQ(stats.ws_refused, held - pool);
  EXPECT_EQ(stats.ws_clients, pool);
}

TEST(server_limits, SlowlorisSocketIsClosedAfterTheHeaderTimeoutHoweverSlowlyItSends) {
  server_options o;
  o.header_timeout = 300ms;  // request_timeout stays 30 s: only the header timeout can close it this soon
  auto s = start_server(o);
  tcp_client slow(s->port());
  // One byte every 50 ms: the whole header would take 2.8 s.
  const std::string request = std::string(half_request) + rest_of_request;
  bool closed = false;
  for (std::size_t i = 0; i < request.size() && !closed; ++i) {
    try {
      slow.send_all(request.substr(i, 1));
    } catch (const std::runtime_error&) {
      closed = true;  // the server has already reset the connection
      break;
    }
    closed = slow.closed_within(50ms);
  }
  EXPECT_TRUE(closed);
  EXPECT_EQ(slow.buffer(), "");
  EXPECT_TRUE(eventually([&] { return s->stats().http_header_timeouts == 1; })) << s->stats().http_header_timeouts;
  EXPECT_EQ(http_exchange(s->port(), "GET", "/x").status, 200);
}

TEST(server_limits, IdleKeepAliveConnectionIsClosedAfterTheHeaderTimeoutAndNotCountedAsSlowloris) {
  server_options o;
  o.header_timeout = 300ms;
  auto s = start_server(o);
  tcp_client client(s->port());
  client.send_all("GET /x HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
  EXPECT_EQ(test::read_response(client).status, 200);
  EXPECT_TRUE(client.closed_within(5000ms));  // not the 30 s request timeout
  EXPECT_EQ(s->stats().http_header_timeouts, 0u);
}

TEST(server_limits, BodyMayTakeLongerThanTheHeaderTimeout) {
  server_options o;
  o.header_timeout = 300ms;
  auto s = start_server(o);
  auto client = busy(s->port());
  std::this_thread::sleep_for(600ms);  // twice the header timeout, well inside the request timeout
  client->send_all("{}");
  const auto r = test::read_response(*client);
  EXPECT_EQ(r.status, 201);
  EXPECT_EQ(json::parse(r.body)["body"], "{}");
}

TEST(server_limits, BodyThatStallsIsClosedAfterTheRequestTimeout) {
  server_options o;
  o.request_timeout = 1s;
  auto s = start_server(o);
  auto client = busy(s->port());
  EXPECT_TRUE(client->closed_within(4000ms));
  EXPECT_EQ(client->buffer(), "");
}

TEST(server_limits, FullPoolOfWaitingConnectionsMakesRoomByClosingTheOldest) {
  auto s = start_server(pool_limits(2, 2));
  auto oldest = half_open(s->port());
  ASSERT_TRUE(eventually([&] { return s->stats().http_connections == 1; }));
  auto newer = half_open(s->port());
  ASSERT_TRUE(eventually([&] { return s->stats().http_connections == 2; }));
  EXPECT_EQ(http_exchange(s->port(), "GET", "/x").status, 200);
  EXPECT_TRUE(oldest->closed_within(2000ms));
  newer->send_all(rest_of_request);  // the newer one was kept, and is served
  EXPECT_EQ(test::read_response(*newer).status, 200);
  EXPECT_EQ(s->stats().http_evicted, 1u);
}

TEST(server_limits, IdleKeepAliveConnectionMakesRoomForANewOne) {
  auto s = start_server(pool_limits(1, 1));
  tcp_client idle(s->port());
  idle.send_all("GET /x HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
  EXPECT_EQ(test::read_response(idle).status, 200);
  ASSERT_TRUE(eventually([&] { return s->stats().http_in_flight == 0; }));  // it waits for its next request
  EXPECT_EQ(http_exchange(s->port(), "GET", "/x").status, 200);
  EXPECT_TRUE(idle.closed_within(2000ms));
  EXPECT_EQ(s->stats().http_evicted, 1u);
}

// With `limit` connections busy, a new one gets 503 with `expected_error`; once one
// of them is answered (and waits, keep-alive), the next new one takes its place.
void expect_busy_connections_refuse_then_make_room(const server_options& o, const std::string& expected_error) {
  auto s = start_server(o);
  auto first = busy(s->port());
  auto second = busy(s->port());
  const auto refused = http_exchange(s->port(), "GET", "/x");
  EXPECT_EQ(refused.status, 503);
  EXPECT_NE(error_of(refused).find(expected_error), std::string::npos) << refused.body;
  EXPECT_EQ(s->stats().http_refused, 1u);

  first->send_all("{}");
  EXPECT_EQ(test::read_response(*first).status, 201);
  ASSERT_TRUE(eventually([&] { return s->stats().http_in_flight == 1; }));  // first waits for its next request
  EXPECT_EQ(http_exchange(s->port(), "GET", "/x").status, 200);
  EXPECT_TRUE(first->closed_within(2000ms));
  second->send_all("{}");  // busy connections are never pushed out
  EXPECT_EQ(test::read_response(*second).status, 201);
  EXPECT_EQ(s->stats().http_evicted, 1u);
}

TEST(server_limits, PoolFullOfRequestsInFlightRefusesANewConnectionWith503) {
  expect_busy_connections_refuse_then_make_room(pool_limits(2, 2),
                                                "at most 2 HTTP connections with a request in flight");
}

TEST(server_limits, AddressWithItsLimitOfRequestsInFlightIsRefusedWith503NamingIt) {
  server_options o;  // the pool's 64 are far away
  o.max_http_per_address = 2;
  expect_busy_connections_refuse_then_make_room(o, "at most 2 HTTP connections per address (127.0.0.1)");
}

TEST(server_limits, WebSocketClientsBeyondThePerAddressLimitGet503AndHttpIsStillServed) {
  server_options o;  // default: 8 per address, 64 in all
  auto s = start_server(o);
  std::vector<std::unique_ptr<ws_client>> clients;
  for (std::size_t i = 0; i < o.max_ws_per_address; ++i) {
    clients.push_back(std::make_unique<ws_client>(s->port()));
    EXPECT_TRUE(clients.back()->upgraded()) << clients.back()->handshake();
  }
  tcp_client refused(s->port());
  refused.send_all("GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                   "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n");
  const auto r = test::read_response(refused);
  EXPECT_EQ(r.status, 503);
  EXPECT_EQ(r.headers.at("content-type"), "application/json");
  EXPECT_NE(error_of(r).find("at most 8 WebSocket clients per address (127.0.0.1)"), std::string::npos) << r.body;
  EXPECT_EQ(s->stats().ws_refused, 1u);
  EXPECT_EQ(http_exchange(s->port(), "GET", "/x").status, 200);

  // A client that leaves frees its place (released just after the session ends: retried, bounded).
  clients.pop_back();
  EXPECT_TRUE(eventually([&] { return ws_client(s->port()).upgraded(); }, 2000ms));
}

TEST(server_limits, LimitOrTimeoutOfZeroIsRefusedNamingTheOption) {
  const auto expect_refused = [](const server_options& o, const std::string& message) {
    try {
      server s(o);
      FAIL() << "accepted: " << message;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  };
  server_options o;
  o.max_ws_per_address = 0;
  expect_refused(o, "max_ws_per_address: expected at least 1, got 0");
  server_options t;
  t.header_timeout = 0ms;
  EXPECT_THROW(server{t}, std::invalid_argument);
  server_options w;
  w.ws_send_timeout = 0ms;  // would reset every client at its first frame
  expect_refused(w, "ws_send_timeout [ms]: expected at least 1, got 0");
}

}  // namespace
}  // namespace relayrig::web
