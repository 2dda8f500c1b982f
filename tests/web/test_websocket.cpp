// relayrig_web's /ws endpoint: the real server on 127.0.0.1 and plain-socket
// WebSocket clients (masked frames built by hand, so that bad input can be sent).
#include <gtest/gtest.h>

#include <atomic>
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
using test::ws_client;
using test::ws_opcode;

class websocket_test : public ::testing::Test {
 protected:
  void start(server_options options = {}) {
    options.port = 0;
    server_ = std::make_unique<server>(options);
    server_->on_ws_connect([] { return R"({"type":"hello","version":"test-1"})"; });
    server_->on_ws_message([](const std::string& text) -> std::string {
      const json message = json::parse(text);
      if (message["type"] == "echo") return json{{"type", "echo"}, {"value", message["value"]}}.dump();
      if (message["type"] == "silent") return "";
      throw std::runtime_error("unknown type " + message["type"].dump());
    });
    server_->start();
  }
  // A connected client that has read its greeting.
  std::unique_ptr<ws_client> connect(int rcvbuf_bytes = 0) {
    auto client = std::make_unique<ws_client>(server_->port(), rcvbuf_bytes);
    EXPECT_TRUE(client->upgraded()) << client->handshake();
    return client;
  }
  void wait_for_clients(std::uint64_t n) {
    ASSERT_TRUE(eventually([&] { return server_->stats().ws_clients == n; })) << server_->stats().ws_clients;
  }

  std::unique_ptr<server> server_;
};

TEST_F(websocket_test, NewClientReceivesTheGreetingFirst) {
  start();
  auto client = connect();
  const auto hello = client->receive_text();
  ASSERT_TRUE(hello);
  EXPECT_EQ(json::parse(*hello)["type"], "hello");
  EXPECT_EQ(json::parse(*hello)["version"], "test-1");
}

TEST_F(websocket_test, PingIsAnsweredWithPong) {
  start();
  auto client = connect();
  client->receive_text();
  client->send(R"({"type":"ping"})");
  const auto pong = client->receive_text();
  ASSERT_TRUE(pong);
  EXPECT_EQ(json::parse(*pong)["type"], "pong");
}

TEST_F(websocket_test, OtherMessagesAreAnsweredByTheCallbackAndItsExceptionsBecomeErrorFrames) {
  start();
  auto client = connect();
  client->receive_text();
  client->send(R"({"type":"echo","value":42})");
  EXPECT_EQ(json::parse(*client->receive_text())["value"], 42);
  client->send(R"({"type":"silent"})");
  client->send(R"({"type":"bogus"})");
  const json error = json::parse(*client->receive_text());  // "silent" sent nothing
  EXPECT_EQ(error["type"], "error");
  EXPECT_NE(error["error"].get<std::string>().find("unknown type"), std::string::npos);
}

TEST_F(websocket_test, BroadcastReachesEveryClientInOrder) {
  start();
  std::vector<std::unique_ptr<ws_client>> clients;
  for (int i = 0; i < 3; ++i) {
    clients.push_back(connect());
    clients.back()->receive_text();
  }
  wait_for_clients(3);
  constexpr int frames = 200;
  for (int i = 0; i < frames; ++i) server_->broadcast(json{{"type", "status"}, {"step", i}}.dump());
  for (auto& client : clients) {
    for (int i = 0; i < frames; ++i) {
      const auto text = client->receive_text();
      ASSERT_TRUE(text) << "frame " << i;
      ASSERT_EQ(json::parse(*text)["step"], i);
    }
  }
  EXPECT_EQ(server_->stats().ws_frames_dropped, 0u);
}

TEST_F(websocket_test, BroadcastFromSeveralThreadsKeepsEachThreadsOrder) {
  start();
  auto client = connect();
  client->receive_text();
  wait_for_clients(1);
  constexpr int per_thread = 100;
  std::vector<std::thread> senders;
  for (int t = 0; t < 2; ++t) {
    senders.emplace_back([&, t] {
      for (int i = 0; i < per_thread; ++i) server_->broadcast(json{{"thread", t}, {"i", i}}.dump());
    });
  }
  for (auto& s : senders) s.join();
  int next[2] = {0, 0};
  for (int n = 0; n < 2 * per_thread; ++n) {
    const auto text = client->receive_text();
    ASSERT_TRUE(text);
    const json frame = json::parse(*text);
    const int t = frame["thread"];
    ASSERT_EQ(frame["i"], next[t]);
    ++next[t];
  }
}

TEST_F(websocket_test, BinaryFrameGetsAnErrorReplyAndIsCounted) {
  start();
  auto client = connect();
  client->receive_text();
  client->send(std::string("\x00\x01\x02", 3), ws_opcode::binary);
  const json error = json::parse(*client->receive_text());
  EXPECT_EQ(error["type"], "error");
  EXPECT_NE(error["error"].get<std::string>().find("binary"), std::string::npos);
  EXPECT_EQ(server_->stats().ws_bad_frames, 1u);
  client->send(R"({"type":"ping"})");  // the connection still works
  EXPECT_EQ(json::parse(*client->receive_text())["type"], "pong");
}

TEST_F(websocket_test, TextThatIsNotAJsonObjectGetsAnErrorReply) {
  start();
  auto client = connect();
  client->receive_text();
  client->send("not json");
  EXPECT_EQ(json::parse(*client->receive_text())["type"], "error");
  client->send("[1,2]");
  EXPECT_EQ(json::parse(*client->receive_text())["type"], "error");
  EXPECT_EQ(server_->stats().ws_bad_frames, 2u);
}

TEST_F(websocket_test, OversizedFrameClosesTheConnectionWithMessageTooBig) {
  server_options options;
  options.max_ws_frame_bytes = 1024;
  start(options);
  auto client = connect();
  client->receive_text();
  client->send(std::string(4096, 'x'));
  const auto frame = client->receive();
  ASSERT_TRUE(frame);
  EXPECT_EQ(frame->opcode, ws_opcode::close);
  EXPECT_EQ(frame->close_code(), 1009);
  EXPECT_TRUE(eventually([&] { return server_->stats().ws_bad_frames == 1; }));
  EXPECT_TRUE(eventually([&] { return server_->stats().ws_clients == 0; }));
}

TEST_F(websocket_test, InvalidUtf8TextClosesTheConnectionAndOthersStayServed) {
  start();
  auto bad = connect();
  auto good = connect();
  bad->receive_text();
  good->receive_text();
  bad->send("{\"type\":\"\xc3\x28\"}");
  const auto frame = bad->receive();
  ASSERT_TRUE(frame);
  EXPECT_EQ(frame->opcode, ws_opcode::close);
  EXPECT_EQ(frame->close_code(), 1007);
  good->send(R"({"type":"ping"})");
  EXPECT_EQ(json::parse(*good->receive_text())["type"], "pong");
}

TEST_F(websocket_test, SlowClientThatNeverReadsDoesNotBlockOthersAndItsDropsAreCounted) {
  server_options options;
  options.max_ws_queue = 8;
  options.ws_send_timeout = 60s;  // this test is about the drops; the reset is the next one's
  start(options);
  auto slow = connect(4096);  // a small receive buffer, and it never reads after this
  auto fast = connect();
  fast->receive_text();
  wait_for_clients(2);
  // Frames large enough to fill the slow client's socket buffers quickly.
  const std::string padding(32 * 1024, 'p');
  constexpr int frames = 400;
  const auto started = std::chrono::steady_clock::now();
  for (int i = 0; i < frames; ++i) {
    server_->broadcast(json{{"i", i}, {"padding", padding}}.dump());
    const auto text = fast->receive_text(2000ms);
    ASSERT_TRUE(text) << "fast client starved at frame " << i;
    ASSERT_EQ(json::parse(*text)["i"], i);
  }
  EXPECT_LT(std::chrono::steady_clock::now() - started, 20s);
  EXPECT_TRUE(eventually([&] { return server_->stats().ws_frames_dropped > 0; }));
  // Bounded: of the slow client's frames, at most the queue and what the sockets
  // hold were kept; the rest were dropped and counted.
  const auto s = server_->stats();
  EXPECT_GE(s.ws_frames_dropped, static_cast<std::uint64_t>(frames / 2)) << s.ws_frames_dropped;
}

TEST_F(websocket_test, ClientThatNeverReadsIsResetAfterTheSendTimeoutWhileTheOthersGetEveryFrame) {
  server_options options;
  options.ws_send_timeout = 300ms;
  start(options);
  auto slow = connect(4096);  // never reads after its handshake
  auto a = connect();
  auto b = connect();
  a->receive_text();
  b->receive_text();
  wait_for_clients(3);
  // Frames until the server has reset the slow client (bounded in count): its socket
  // buffers fill within a few hundred of these, then its write stalls for 300 ms.
  const std::string padding(32 * 1024, 'p');
  int sent = 0;
  for (; sent < 3000 && server_->stats().ws_slow_closed == 0; ++sent) {
    server_->broadcast(json{{"i", sent}, {"padding", padding}}.dump());
    for (auto* reader : {a.get(), b.get()}) {
      const auto text = reader->receive_text(2000ms);
      ASSERT_TRUE(text) << "a reading client starved at frame " << sent;
      ASSERT_EQ(json::parse(*text)["i"], sent);  // every frame, in order: nothing dropped for a reader
    }
    std::this_thread::sleep_for(1ms);
  }
  EXPECT_EQ(server_->stats().ws_slow_closed, 1u) << "after " << sent << " frames";
  wait_for_clients(2);
  EXPECT_TRUE(slow->tcp().closed_within(3000ms));  // reset: its unread bytes are gone with it
  // The others go on as before.
  for (int i = 0; i < 20; ++i) {
    server_->broadcast(json{{"after", i}}.dump());
    for (auto* reader : {a.get(), b.get()}) {
      const auto text = reader->receive_text(2000ms);
      ASSERT_TRUE(text);
      EXPECT_EQ(json::parse(*text)["after"], i);
    }
  }
  EXPECT_EQ(server_->stats().ws_slow_closed, 1u);  // only the one that does not read
}

TEST_F(websocket_test, StopWhileClientsAreConnectedClosesThemWithGoingAway) {
  start();
  auto a = connect();
  auto b = connect();
  auto slow = connect(4096);
  a->receive_text();
  b->receive_text();
  wait_for_clients(3);
  // 800 KiB each: more than a socket's send buffer (ws_send_buffer_bytes), so the
  // readers read while the server stops, as a browser does; the slow one's writes stay in flight.
  for (int i = 0; i < 50; ++i) server_->broadcast(std::string(16 * 1024, 'x'));
  std::vector<std::optional<test::ws_frame>> last(2);
  std::vector<std::thread> readers;
  for (std::size_t r = 0; r < 2; ++r) {
    readers.emplace_back([&, r, client = r == 0 ? a.get() : b.get()] {
      for (int i = 0; i < 100; ++i) {
        last[r] = client->receive(3000ms);
        if (!last[r] || last[r]->opcode == ws_opcode::close) break;
      }
    });
  }
  const auto started = std::chrono::steady_clock::now();
  server_->stop();
  EXPECT_LT(std::chrono::steady_clock::now() - started, 3s);
  for (auto& t : readers) t.join();
  for (const auto& frame : last) {
    ASSERT_TRUE(frame);
    EXPECT_EQ(frame->opcode, ws_opcode::close);
    EXPECT_EQ(frame->close_code(), 1001);
  }
  EXPECT_TRUE(slow->tcp().closed_within(3000ms));
  server_->broadcast("after stop");  // harmless
  server_.reset();                   // the destructor after stop() is harmless too
}

TEST_F(websocket_test, UpgradeFromAnotherSiteIsRefused) {
  start();
  ws_client client(server_->port(), 0, "Origin: http://evil.example\r\n");
  EXPECT_FALSE(client.upgraded());
  EXPECT_EQ(client.handshake().rfind("HTTP/1.1 403", 0), 0u) << client.handshake();
}

TEST_F(websocket_test, UpgradeElsewhereThanWsIs404) {
  start();
  test::tcp_client client(server_->port());
  client.send_all("GET /other HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                  "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n");
  EXPECT_EQ(test::read_response(client).status, 404);
}

TEST_F(websocket_test, StatisticsCountClientsAndFramesSent) {
  start();
  {
    auto client = connect();
    client->receive_text();
    wait_for_clients(1);
    server_->broadcast("{}");
    client->receive_text();
    EXPECT_TRUE(eventually([&] { return server_->stats().ws_frames_sent == 2; }));  // greeting + broadcast
  }
  wait_for_clients(0);
}

TEST(websocket_server, ManyConnectDisconnectCyclesLeaveNoClientsBehind) {
  server_options options;
  options.port = 0;
  server s(options);
  s.start();
  for (int i = 0; i < 50; ++i) {
    ws_client client(s.port());
    ASSERT_TRUE(client.upgraded());
    if (i % 2 == 0) client.send(R"({"type":"ping"})");
  }
  EXPECT_TRUE(eventually([&] { return s.stats().ws_clients == 0; }));
}

}  // namespace
}  // namespace relayrig::web
