// relayrig_web over HTTP: the real server on 127.0.0.1, an ephemeral port, routes
// of the test's own, and a plain-socket client.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "web/request_target.hpp"
#include "web/server.hpp"
#include "web/static_files.hpp"
#include "web/socket_client.hpp"

namespace relayrig::web {
namespace {

using test::http_exchange;
using json = nlohmann::json;

// A static root with an index, a script and a secret next to (outside) the root.
class static_tree {
 public:
  static_tree() {
    base_ = std::filesystem::temp_directory_path() /
            ("relayrig_web_static_" + std::to_string(::getpid()) + "_" + std::to_string(counter_++));
    std::filesystem::create_directories(base_ / "root" / "sub");
    write(base_ / "root" / "index.html", "<!doctype html><title>dashboard</title>");
    write(base_ / "root" / "app.js", "console.log('relayrig');");
    write(base_ / "root" / "style.css", "body{}");
    write(base_ / "root" / "sub" / "plot.svg", "<svg/>");
    write(base_ / "secret.txt", "do not serve");
    std::filesystem::create_symlink(base_ / "secret.txt", base_ / "root" / "link_out.txt");
  }
  ~static_tree() {
    std::error_code ignored;
    std::filesystem::remove_all(base_, ignored);
  }
  std::string root() const { return (base_ / "root").string(); }

 private:
  static void write(const std::filesystem::path& file, const std::string& content) { std::ofstream(file) << content; }
  static inline int counter_ = 0;
  std::filesystem::path base_;
};

// Starts a server with the routes most tests use.
class http_server_test : public ::testing::Test {
 protected:
  void SetUp() override {
    server_options options;
    options.port = 0;
    options.static_dir = tree_.root();
    options.max_body_bytes = 1024;
    start(options);
  }
  void start(const server_options& options) {
    server_ = std::make_unique<server>(options);
    server_->route("GET", "/api/health", [](const http_request&) {
      return http_reply{200, R"({"ok":true,"version":"test"})"};
    });
    server_->route("GET", "/api/echo", [](const http_request& r) {
      return http_reply{200, json{{"method", r.method}, {"path", r.path}, {"query", r.query}}.dump()};
    });
    server_->route("POST", "/api/echo", [](const http_request& r) {
      return http_reply{201, json{{"body", r.body}}.dump()};
    });
    server_->route("GET", "/api/runs/", [](const http_request& r) {
      return http_reply{200, json{{"run", r.path.substr(std::string("/api/runs/").size())}}.dump()};
    });
    server_->route("GET", "/api/throws", [](const http_request&) -> http_reply {
      throw std::runtime_error("store unavailable");
    });
    server_->route("GET", "/api/bad_status", [](const http_request&) { return http_reply{42, "{}"}; });
    server_->route("GET", "/api/text", [](const http_request&) {
      return http_reply{200, "plain", "text/plain; charset=utf-8"};
    });
    server_->start();
    port_ = server_->port();
  }

  static_tree tree_;
  std::unique_ptr<server> server_;
  unsigned short port_ = 0;
};

TEST_F(http_server_test, BindsAnEphemeralPortWhenAskedForPortZero) { EXPECT_NE(port_, 0); }

TEST_F(http_server_test, ExactRouteAnswersWithItsJsonBody) {
  const auto r = http_exchange(port_, "GET", "/api/health");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.headers.at("content-type"), "application/json");
  EXPECT_EQ(json::parse(r.body)["ok"], true);
}

TEST_F(http_server_test, QueryAndPathArePercentDecodedForTheHandler) {
  const auto r = http_exchange(port_, "GET", "/api/echo?rig_id=bench%201&loop=current+loop&flag");
  ASSERT_EQ(r.status, 200);
  const json body = json::parse(r.body);
  EXPECT_EQ(body["path"], "/api/echo");
  EXPECT_EQ(body["query"]["rig_id"], "bench 1");
  EXPECT_EQ(body["query"]["loop"], "current loop");
  EXPECT_EQ(body["query"]["flag"], "");
}

TEST_F(http_server_test, PrefixRouteReceivesEveryPathBelowIt) {
  const auto r = http_exchange(port_, "GET", "/api/runs/42");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(json::parse(r.body)["run"], "42");
}

TEST_F(http_server_test, PostBodyReachesTheHandlerAndItsStatusIsKept) {
  const auto r = http_exchange(port_, "POST", "/api/echo", R"({"rig_id":"a"})", "Content-Type: application/json\r\n");
  EXPECT_EQ(r.status, 201);
  EXPECT_EQ(json::parse(r.body)["body"], R"({"rig_id":"a"})");
}

TEST_F(http_server_test, HandlerContentTypeIsSent) {
  const auto r = http_exchange(port_, "GET", "/api/text");
  EXPECT_EQ(r.headers.at("content-type"), "text/plain; charset=utf-8");
  EXPECT_EQ(r.body, "plain");
}

TEST_F(http_server_test, UnknownRouteIs404WithJsonErrorNamingThePath) {
  const auto r = http_exchange(port_, "GET", "/api/nothing");
  EXPECT_EQ(r.status, 404);
  EXPECT_EQ(r.headers.at("content-type"), "application/json");
  EXPECT_NE(json::parse(r.body)["error"].get<std::string>().find("/api/nothing"), std::string::npos);
}

TEST_F(http_server_test, WrongMethodIs405WithAllowHeaderAndJsonError) {
  const auto r = http_exchange(port_, "DELETE", "/api/echo");
  EXPECT_EQ(r.status, 405);
  EXPECT_EQ(r.headers.at("allow"), "GET, POST");
  const std::string error = json::parse(r.body)["error"];
  EXPECT_NE(error.find("GET, POST"), std::string::npos);
  EXPECT_NE(error.find("DELETE"), std::string::npos);
}

TEST_F(http_server_test, BodyOverTheLimitIs413WithJsonError) {
  const auto r = http_exchange(port_, "POST", "/api/echo", std::string(4096, 'x'));
  EXPECT_EQ(r.status, 413);
  EXPECT_NE(json::parse(r.body)["error"].get<std::string>().find("1024 bytes"), std::string::npos);
}

TEST_F(http_server_test, ExpectContinueIsAnsweredBeforeTheBodyIsSent) {
  test::tcp_client client(port_);
  client.send_all("POST /api/echo HTTP/1.1\r\nHost: 127.0.0.1\r\nExpect: 100-continue\r\nContent-Length: 4\r\n\r\n");
  ASSERT_TRUE(client.fill_until("\r\n\r\n", std::chrono::milliseconds(2000)));
  EXPECT_EQ(client.buffer().rfind("HTTP/1.1 100 Continue", 0), 0u) << client.buffer();
  client.take(client.buffer().find("\r\n\r\n") + 4);
  client.send_all("{\"a\"");
  const auto r = test::read_response(client);
  EXPECT_EQ(r.status, 201);
  EXPECT_EQ(json::parse(r.body)["body"], "{\"a\"");
}

TEST_F(http_server_test, DeclaredBodyOverTheLimitIs413BeforeTheBodyIsSent) {
  test::tcp_client client(port_);
  client.send_all("POST /api/echo HTTP/1.1\r\nHost: 127.0.0.1\r\nExpect: 100-continue\r\nContent-Length: 999999\r\n\r\n");
  const auto r = test::read_response(client);
  EXPECT_EQ(r.status, 413);
  EXPECT_NE(json::parse(r.body)["error"].get<std::string>().find("1024 bytes"), std::string::npos);
}

TEST_F(http_server_test, HandlerExceptionIs500WithJsonErrorAndTheServerKeepsServing) {
  const auto r = http_exchange(port_, "GET", "/api/throws");
  EXPECT_EQ(r.status, 500);
  EXPECT_NE(json::parse(r.body)["error"].get<std::string>().find("store unavailable"), std::string::npos);
  EXPECT_EQ(http_exchange(port_, "GET", "/api/health").status, 200);
}

TEST_F(http_server_test, HandlerStatusOutsideHttpRangeIs500NamingIt) {
  const auto r = http_exchange(port_, "GET", "/api/bad_status");
  EXPECT_EQ(r.status, 500);
  EXPECT_NE(json::parse(r.body)["error"].get<std::string>().find("got 42"), std::string::npos);
}

TEST_F(http_server_test, MalformedRequestIs400AndTheServerKeepsServing) {
  test::tcp_client client(port_);
  client.send_all("THIS IS NOT HTTP\r\n\r\n");
  const auto r = test::read_response(client);
  EXPECT_EQ(r.status, 400);
  EXPECT_TRUE(json::parse(r.body).contains("error"));
  EXPECT_EQ(http_exchange(port_, "GET", "/api/health").status, 200);
}

TEST_F(http_server_test, KeepAliveConnectionServesSeveralRequestsInOrder) {
  test::tcp_client client(port_);
  const std::string host = "Host: 127.0.0.1\r\n";
  client.send_all("GET /api/runs/1 HTTP/1.1\r\n" + host + "\r\nGET /api/runs/2 HTTP/1.1\r\n" + host + "\r\n");
  EXPECT_EQ(json::parse(test::read_response(client).body)["run"], "1");
  EXPECT_EQ(json::parse(test::read_response(client).body)["run"], "2");
}

TEST_F(http_server_test, StaticFilesAreServedWithTheirMimeTypes) {
  auto r = http_exchange(port_, "GET", "/");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.headers.at("content-type"), "text/html; charset=utf-8");
  EXPECT_NE(r.body.find("dashboard"), std::string::npos);
  r = http_exchange(port_, "GET", "/app.js");
  EXPECT_EQ(r.headers.at("content-type"), "text/javascript; charset=utf-8");
  r = http_exchange(port_, "GET", "/style.css");
  EXPECT_EQ(r.headers.at("content-type"), "text/css; charset=utf-8");
  r = http_exchange(port_, "GET", "/sub/plot.svg");
  EXPECT_EQ(r.headers.at("content-type"), "image/svg+xml");
  EXPECT_EQ(r.headers.at("x-content-type-options"), "nosniff");
}

TEST_F(http_server_test, HeadOfAStaticFileSendsItsLengthWithoutTheBody) {
  test::tcp_client client(port_);
  client.send_all("HEAD /app.js HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\nGET /api/runs/7 HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
  ASSERT_TRUE(client.fill_until("\r\n\r\n", std::chrono::milliseconds(5000)));
  const std::size_t end = client.buffer().find("\r\n\r\n");
  const std::string head = client.take(end + 4);
  EXPECT_NE(head.find("Content-Length: 24"), std::string::npos) << head;
  // The next response follows directly: no body bytes in between.
  EXPECT_EQ(json::parse(test::read_response(client).body)["run"], "7");
}

TEST_F(http_server_test, PathTraversalAttemptsNeverLeaveTheStaticRoot) {
  for (const std::string target : {"/../secret.txt", "/sub/../../secret.txt", "/%2e%2e/secret.txt",
                                   "/%2E%2E%2fsecret.txt", "/sub/%2e%2e/%2e%2e/secret.txt", "/..%5csecret.txt",
                                   "//etc/passwd", "/%2fetc/passwd", "/link_out.txt", "/./index.html"}) {
    const auto r = http_exchange(port_, "GET", target);
    EXPECT_TRUE(r.status == 400 || r.status == 404) << target << " → " << r.status;
    EXPECT_EQ(r.body.find("do not serve"), std::string::npos) << target;
    EXPECT_TRUE(json::parse(r.body).contains("error")) << target;
  }
}

TEST_F(http_server_test, AbsoluteFormAndMalformedEscapesAreRejectedWith400) {
  EXPECT_EQ(http_exchange(port_, "GET", "/%zz").status, 400);
  EXPECT_EQ(http_exchange(port_, "GET", "/app.js%00.html").status, 400);
  EXPECT_EQ(http_exchange(port_, "GET", "http://127.0.0.1/etc/passwd").status, 400);
}

TEST_F(http_server_test, PostToAStaticFileIs405) {
  EXPECT_EQ(http_exchange(port_, "POST", "/app.js", "x").status, 405);
}

TEST_F(http_server_test, WsPathWithoutUpgradeIs426) { EXPECT_EQ(http_exchange(port_, "GET", "/ws").status, 426); }

TEST_F(http_server_test, CrossSiteBrowserPostIsRefusedWith403) {
  const auto r = http_exchange(port_, "POST", "/api/echo", "{}", "Origin: http://evil.example\r\n");
  EXPECT_EQ(r.status, 403);
  EXPECT_NE(json::parse(r.body)["error"].get<std::string>().find("origin"), std::string::npos);
  const auto same = http_exchange(port_, "POST", "/api/echo", "{}",
                                  "Origin: http://127.0.0.1:" + std::to_string(port_) + "\r\n");
  EXPECT_EQ(same.status, 201);
}

TEST_F(http_server_test, StatisticsCountRequestsAndErrors) {
  http_exchange(port_, "GET", "/api/health");
  http_exchange(port_, "GET", "/api/nothing");
  const auto s = server_->stats();
  EXPECT_EQ(s.http_requests, 2u);
  EXPECT_EQ(s.http_errors, 1u);
}

TEST_F(http_server_test, RouteAfterStartIsALogicError) {
  EXPECT_THROW(server_->route("GET", "/late", [](const http_request&) { return http_reply{}; }), std::logic_error);
}

TEST(http_server, BindFailureThrowsNamingAddressAndPort) {
  server_options any_port;
  any_port.port = 0;
  server first(any_port);
  first.start();
  server_options taken;
  taken.port = first.port();
  server second(taken);
  try {
    second.start();
    FAIL() << "second bind on the same port succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("127.0.0.1:" + std::to_string(first.port())), std::string::npos) << e.what();
  }
}

TEST(http_server, InvalidAddressThrowsNamingIt) {
  server_options options;
  options.address = "not-an-address";
  options.port = 0;
  server s(options);
  EXPECT_THROW(s.start(), std::runtime_error);
}

TEST(request_target, DecodesPathAndQueryAndRejectsBadEscapes) {
  const auto t = parse_request_target("/a%20b?x=1%2B1&y=a+b");
  EXPECT_EQ(t.path, "/a b");
  EXPECT_EQ(t.query.at("x"), "1+1");
  EXPECT_EQ(t.query.at("y"), "a b");
  EXPECT_THROW(parse_request_target("/%4"), std::invalid_argument);
  EXPECT_THROW(parse_request_target("/%00"), std::invalid_argument);
  EXPECT_THROW(parse_request_target("relative"), std::invalid_argument);
}

TEST(request_target, SafeStaticPathRefusesDotSegmentsAndBackslashes) {
  EXPECT_TRUE(is_safe_static_path("/"));
  EXPECT_TRUE(is_safe_static_path("/vendor/uPlot.min.css"));
  EXPECT_TRUE(is_safe_static_path("/sub/"));
  EXPECT_FALSE(is_safe_static_path("/../x"));
  EXPECT_FALSE(is_safe_static_path("/a/.."));
  EXPECT_FALSE(is_safe_static_path("/./a"));
  EXPECT_FALSE(is_safe_static_path("//etc/passwd"));
  EXPECT_FALSE(is_safe_static_path("/a\\..\\b"));
  EXPECT_FALSE(is_safe_static_path("/c:/x"));
}

TEST(static_files, MimeTypesCoverTheDashboardFiles) {
  EXPECT_EQ(mime_type_for("index.html"), "text/html; charset=utf-8");
  EXPECT_EQ(mime_type_for("uPlot.iife.min.js"), "text/javascript; charset=utf-8");
  EXPECT_EQ(mime_type_for("uPlot.min.css"), "text/css; charset=utf-8");
  EXPECT_EQ(mime_type_for("LOGO.PNG"), "image/png");
  EXPECT_EQ(mime_type_for("blob"), "application/octet-stream");
}

TEST(json_error, EscapesQuotesAndKeepsInvalidUtf8Valid) {
  const std::string body = json_error("path: got \"\xff\"");
  EXPECT_TRUE(json::accept(body)) << body;
}

}  // namespace
}  // namespace relayrig::web
