// Accounts and roles of relayrig_web (web/tokens.hpp, web/auth.hpp): the tokens
// file, the Host allowlist, sign-in and its limit, sessions, the WebSocket's
// sign-in, the audit hook and TLS, against the real server on 127.0.0.1 with a
// plain-socket (and an OpenSSL) client.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "web/auth.hpp"
#include "web/server.hpp"
#include "web/socket_client.hpp"
#include "web/tls_client.hpp"
#include "web/tokens.hpp"

namespace relayrig::web {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;
using test::http_exchange;
using test::ws_client;
using test::ws_opcode;

std::string temp_path(const std::string& name) {
  static int counter = 0;
  return (std::filesystem::temp_directory_path() /
          ("relayrig_auth_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) + "_" + name))
      .string();
}

std::string file_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

unsigned file_mode(const std::string& path) {
  struct stat st {};
  ::stat(path.c_str(), &st);
  return st.st_mode & 0777;
}

// A tokens file of one token per role, and a revoked one.
struct token_set {
  std::string file = temp_path("tokens.json");
  added_token viewer = add_token(file, role::viewer);
  added_token operator_ = add_token(file, role::operator_);
  added_token admin = add_token(file, role::admin);
  added_token revoked = add_token(file, role::operator_);
  token_set() { revoke_token(file, revoked.id); }
  ~token_set() {
    std::filesystem::remove(file);
    std::filesystem::remove(file + ".lock");
  }
};

std::string bearer(const std::string& token) { return "Authorization: Bearer " + token + "\r\n"; }

TEST(tokens_file, KeepsOnlyHashesWithMode0600AndTokensAre32RandomBytesInBase64url) {
  token_set t;
  EXPECT_EQ(file_mode(t.file), 0600u);
  const std::string text = file_text(t.file);
  for (const auto* token : {&t.viewer, &t.operator_, &t.admin, &t.revoked}) {
    EXPECT_EQ(token->token.size(), 43u);  // 32 bytes, base64url without padding
    EXPECT_EQ(token->token.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_"),
              std::string::npos);
    EXPECT_EQ(text.find(token->token), std::string::npos) << "a token in plain text in the file";
    EXPECT_NE(text.find(sha256_hex(token->token)), std::string::npos);
    EXPECT_EQ(token->id.rfind("t-", 0), 0u);
  }
  const auto records = read_tokens_file(t.file);
  ASSERT_EQ(records.size(), 4u);
  EXPECT_EQ(records[0].level, role::viewer);
  EXPECT_EQ(records[2].level, role::admin);
  EXPECT_TRUE(records[0].revoked_utc.empty());
  EXPECT_FALSE(records[3].revoked_utc.empty());
  // SHA-256 of "abc" (FIPS 180-2, appendix B.1).
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_NE(random_base64url(32), random_base64url(32));
  EXPECT_TRUE(equal_in_constant_time("abc", "abc"));
  EXPECT_FALSE(equal_in_constant_time("abc", "abd"));
  EXPECT_FALSE(equal_in_constant_time("abc", "abcd"));
}

TEST(tokens_file, ATokenStoreVerifiesValidTokensAndSeesARevocationWithoutARestart) {
  token_set t;
  token_store store(t.file);
  EXPECT_EQ(store.verify(t.operator_.token)->id, t.operator_.id);
  EXPECT_EQ(store.verify(t.operator_.token)->level, role::operator_);
  EXPECT_FALSE(store.verify(t.revoked.token));
  EXPECT_FALSE(store.verify(t.viewer.token + "x"));
  EXPECT_FALSE(store.verify(""));
  revoke_token(t.file, t.viewer.id);
  // Re-read when the file changes, at most every 500 ms: bounded wait for it.
  EXPECT_TRUE(test::eventually([&] { return !store.verify(t.viewer.token); }, 3000ms));
  EXPECT_FALSE(store.valid(t.viewer.id));
  EXPECT_TRUE(store.valid(t.admin.id));
  EXPECT_FALSE(revoke_token(t.file, "t-00000000"));
}

TEST(tokens_file, AFileOthersMayReadOrNotInTheFormatIsRefusedNamingWhy) {
  token_set t;
  ::chmod(t.file.c_str(), 0644);
  try {
    read_tokens_file(t.file);
    FAIL() << "a world-readable tokens file was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("mode 0644"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("chmod 600"), std::string::npos) << e.what();
  }
  EXPECT_THROW(token_store{t.file}, std::invalid_argument);
  const std::string bad = temp_path("bad.json");
  {
    std::ofstream(bad) << R"({"format":"relayrig-tokens 1","tokens":[{"id":"t-1","role":"root","sha256":"00"}]})";
  }
  ::chmod(bad.c_str(), 0600);
  try {
    read_tokens_file(bad);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tokens[0].role: expected viewer, operator or admin, got root"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(read_tokens_file(temp_path("absent.json")), std::invalid_argument);
  std::filesystem::remove(bad);
}

TEST(host_allowlist, AcceptsTheListedNamesOnTheBoundPortAndNothingElse) {
  const auto allowed = default_allowed_hosts("127.0.0.1");
  EXPECT_TRUE(host_allowed("127.0.0.1:8080", allowed, 8080));
  EXPECT_TRUE(host_allowed("localhost:8080", allowed, 8080));
  EXPECT_TRUE(host_allowed("LocalHost:8080", allowed, 8080));
  EXPECT_TRUE(host_allowed("localhost", allowed, 8080));  // no port: the name is what rebinding changes
  EXPECT_FALSE(host_allowed("localhost:8081", allowed, 8080));
  EXPECT_FALSE(host_allowed("attacker.example:8080", allowed, 8080));
  EXPECT_FALSE(host_allowed("localhost.attacker.example:8080", allowed, 8080));
  EXPECT_FALSE(host_allowed("", allowed, 8080));
  const std::vector<std::string> mine{"rig.lab.example", "proxy.example:443", "[::1]"};
  EXPECT_TRUE(host_allowed("rig.lab.example:8080", mine, 8080));
  EXPECT_TRUE(host_allowed("proxy.example:443", mine, 8080));
  EXPECT_TRUE(host_allowed("proxy.example", mine, 8080));
  EXPECT_FALSE(host_allowed("proxy.example:8080", mine, 8080));
  EXPECT_TRUE(host_allowed("[::1]:8080", mine, 8080));
  EXPECT_FALSE(host_allowed("127.0.0.1:8080", mine, 8080));
  EXPECT_EQ(default_allowed_hosts("10.0.0.5"), (std::vector<std::string>{"localhost", "127.0.0.1", "10.0.0.5"}));
  EXPECT_EQ(default_allowed_hosts("0.0.0.0"), (std::vector<std::string>{"localhost", "127.0.0.1"}));
  EXPECT_EQ(cookie_value("a=1; relayrig_session=xyz; b=2", "relayrig_session"), "xyz");
  EXPECT_EQ(cookie_value("relayrig_sessionx=1", "relayrig_session"), "");
  EXPECT_TRUE(is_loopback_address("127.0.0.1"));
  EXPECT_TRUE(is_loopback_address("127.1.2.3"));
  EXPECT_TRUE(is_loopback_address("::1"));
  EXPECT_FALSE(is_loopback_address("0.0.0.0"));
  EXPECT_FALSE(is_loopback_address("192.168.1.5"));
  EXPECT_FALSE(is_loopback_address("localhost"));  // a name: the server binds addresses only
}

TEST(authenticator, FailedSignInsFromOneAddressAreLimitedThenAgeOut) {
  token_set t;
  auth_options o;
  o.tokens_file = t.file;
  o.max_failed_logins = 3;
  o.failed_login_window = std::chrono::seconds(1);
  authenticator auth(o);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(auth.sign_in("wrong", "10.0.0.9", false).status, 401);
  const auto limited = auth.sign_in(t.admin.token, "10.0.0.9", false);  // even the right token, now
  EXPECT_EQ(limited.status, 429);
  EXPECT_GE(limited.retry_after_s, 1);
  EXPECT_NE(limited.error.find("3 failed sign-ins from 10.0.0.9"), std::string::npos) << limited.error;
  EXPECT_EQ(auth.sign_in(t.admin.token, "10.0.0.10", false).status, 0);  // another address is not affected
  // After the window the address may try again (bounded wait: the window is 1 s).
  EXPECT_TRUE(test::eventually([&] { return auth.sign_in(t.admin.token, "10.0.0.9", false).status == 0; }, 3000ms));
}

TEST(authenticator, SessionsEndWithTheirTokenOrTheirLifetimeAndBearerWinsOverTheCookie) {
  token_set t;
  auth_options o;
  o.tokens_file = t.file;
  o.session_lifetime = std::chrono::seconds(1);
  authenticator auth(o);
  const auto signed_in = auth.sign_in(t.viewer.token, "127.0.0.1", true);
  ASSERT_EQ(signed_in.status, 0);
  ASSERT_EQ(signed_in.who.session_id.size(), 43u);
  const std::string cookie = "relayrig_session=" + signed_in.who.session_id;
  EXPECT_EQ(auth.identify("", cookie, "127.0.0.1").who.level, role::viewer);
  EXPECT_EQ(auth.identify("Bearer " + t.admin.token, cookie, "127.0.0.1").who.level, role::admin);
  EXPECT_EQ(auth.identify("Basic dXNlcjpwYXNz", cookie, "127.0.0.1").status, 401);
  EXPECT_EQ(auth.identify("", "relayrig_session=forged", "127.0.0.1").who.level, role::none);
  const std::string set_cookie = auth.session_cookie(signed_in.who.session_id);
  EXPECT_NE(set_cookie.find("HttpOnly"), std::string::npos);
  EXPECT_NE(set_cookie.find("SameSite=Strict"), std::string::npos);
  EXPECT_NE(set_cookie.find("Max-Age=1"), std::string::npos);
  EXPECT_TRUE(test::eventually([&] { return auth.identify("", cookie, "127.0.0.1").who.level == role::none; }, 3000ms));
  // Revoking the token ends its sessions.
  o.session_lifetime = std::chrono::hours(1);
  authenticator auth2(o);
  const auto s2 = auth2.sign_in(t.operator_.token, "127.0.0.1", true);
  EXPECT_TRUE(auth2.still_valid(s2.who));
  revoke_token(t.file, t.operator_.id);
  EXPECT_TRUE(test::eventually([&] { return !auth2.still_valid(s2.who); }, 3000ms));
  EXPECT_EQ(auth2.identify("", "relayrig_session=" + s2.who.session_id, "127.0.0.1").who.level, role::none);
}

// A server with tokens, routes of each role, an audit sink and a greeting.
class auth_server_test : public ::testing::Test {
 protected:
  void SetUp() override {
    server_options o;
    o.port = 0;
    o.auth.tokens_file = tokens_.file;
    o.auth.max_failed_logins = 5;
    o.auth.failed_login_window = std::chrono::seconds(10);
    start(o);
  }
  void start(server_options o) {
    server_ = std::make_unique<server>(o);
    server_->route("GET", "/api/read", [](const http_request& r) {
      return http_reply{200, json{{"by", r.who.token_id}, {"role", role_name(r.who.level)}}.dump()};
    });
    server_->route("POST", "/api/act", [](const http_request&) { return http_reply{202, R"({"done":true})"}; });
    server_->route("GET", "/api/secrets", [](const http_request&) { return http_reply{200, "{}"}; }, role::admin);
    server_->route("POST", "/api/stop", [](const http_request&) { return http_reply{200, "{}"}; }, role::viewer);
    server_->route("GET", "/api/open", [](const http_request&) { return http_reply{200, "{}"}; }, role::none);
    server_->on_ws_connect([] { return std::string(R"({"type":"hello"})"); });
    server_->on_audit([this](const audit_record& a) {
      std::lock_guard lock(mutex_);
      audit_.push_back(a);
    });
    server_->start();
  }
  unsigned short port() const { return server_->port(); }
  test::http_response get(const std::string& target, const std::string& headers = "") {
    return http_exchange(port(), "GET", target, "", headers);
  }
  test::http_response post(const std::string& target, const std::string& body, const std::string& headers = "") {
    return http_exchange(port(), "POST", target, body, headers);
  }
  std::vector<audit_record> audit() {
    std::lock_guard lock(mutex_);
    return audit_;
  }

  token_set tokens_;
  std::unique_ptr<server> server_;
  std::mutex mutex_;
  std::vector<audit_record> audit_;
};

TEST_F(auth_server_test, EachRouteAnswersItsRoleAnd401Or403OthersWithJson) {
  struct row {
    std::string method, target;
    int none, viewer, operator_, admin, revoked;
  };
  const std::vector<row> rows{{"GET", "/api/read", 401, 200, 200, 200, 401},
                              {"POST", "/api/act", 401, 403, 202, 202, 401},
                              {"GET", "/api/secrets", 401, 403, 403, 200, 401},
                              {"POST", "/api/stop", 401, 200, 200, 200, 401},
                              {"GET", "/api/open", 200, 200, 200, 200, 401}};
  const std::vector<std::pair<std::string, std::string>> callers{{"none", ""},
                                                                  {"viewer", tokens_.viewer.token},
                                                                  {"operator", tokens_.operator_.token},
                                                                  {"admin", tokens_.admin.token},
                                                                  {"revoked", tokens_.revoked.token}};
  const auto read = json::parse(get("/api/read", bearer(tokens_.operator_.token)).body);
  EXPECT_EQ(read["by"], tokens_.operator_.id);  // the handler learns the caller's id
  EXPECT_EQ(read["role"], "operator");
  auto forbidden = post("/api/act", "{}", bearer(tokens_.viewer.token));
  EXPECT_EQ(json::parse(forbidden.body)["error"], "role: POST /api/act needs operator, token " + tokens_.viewer.id + " is viewer");
  // The revoked token's failures count against 127.0.0.1: the limit is for this test 5 in 10 s, and
  // five rows make five failures, the last request of the test from this address that presents a token.
  for (const auto& r : rows) {
    const int want[] = {r.none, r.viewer, r.operator_, r.admin, r.revoked};
    for (std::size_t c = 0; c < callers.size(); ++c) {
      const std::string headers = callers[c].second.empty() ? "" : bearer(callers[c].second);
      auto reply = r.method == "GET" ? get(r.target, headers) : post(r.target, "{}", headers);
      EXPECT_EQ(reply.status, want[c]) << r.method << " " << r.target << " as " << callers[c].first << ": " << reply.body;
      const json body = json::parse(reply.body, nullptr, false);
      EXPECT_TRUE(body.is_object()) << reply.body;
      if (reply.status >= 400) { EXPECT_TRUE(body.contains("error")) << reply.body; }
      if (reply.status == 401) { EXPECT_EQ(reply.headers["www-authenticate"], "Bearer realm=\"relayrig\""); }
    }
  }
}

TEST_F(auth_server_test, LoginGivesAnHttpOnlyStrictSessionCookieThatLogoutEnds) {
  EXPECT_EQ(json::parse(get("/api/session").body),
            (json{{"auth", "tokens"}, {"signed_in", false}, {"role", nullptr}, {"token_id", nullptr}, {"expires_utc", nullptr}}));
  auto login = post("/api/login", json{{"token", tokens_.operator_.token}}.dump());
  ASSERT_EQ(login.status, 200) << login.body;
  const std::string set_cookie = login.headers["set-cookie"];
  EXPECT_NE(set_cookie.find("HttpOnly"), std::string::npos) << set_cookie;
  EXPECT_NE(set_cookie.find("SameSite=Strict"), std::string::npos) << set_cookie;
  EXPECT_EQ(set_cookie.find("Secure"), std::string::npos);  // plain HTTP: a Secure cookie would not come back
  EXPECT_EQ(set_cookie.find(tokens_.operator_.token), std::string::npos);  // a session id, not the token
  const std::string cookie = "Cookie: " + set_cookie.substr(0, set_cookie.find(';')) + "\r\n";
  const json session = json::parse(login.body);
  EXPECT_EQ(session["role"], "operator");
  EXPECT_EQ(session["token_id"], tokens_.operator_.id);
  EXPECT_TRUE(session["expires_utc"].is_string());
  EXPECT_EQ(post("/api/act", "{}", cookie).status, 202);
  EXPECT_EQ(json::parse(get("/api/session", cookie).body)["signed_in"], true);
  auto logout = post("/api/logout", "{}", cookie);
  EXPECT_EQ(logout.status, 200);
  EXPECT_NE(logout.headers["set-cookie"].find("Max-Age=0"), std::string::npos);
  EXPECT_EQ(post("/api/act", "{}", cookie).status, 401);
  // Bad sign-ins: each a JSON error naming the field.
  EXPECT_EQ(post("/api/login", "not json").status, 400);
  EXPECT_EQ(json::parse(post("/api/login", R"({"token":42})").body)["error"], "token: expected a string, got number");
  EXPECT_EQ(post("/api/login", R"([1])").status, 400);
  EXPECT_EQ(post("/api/login", json{{"token", tokens_.revoked.token}}.dump()).status, 401);
}

TEST_F(auth_server_test, FailedSignInsAre429AfterFiveAndTheServerKeepsServing) {
  for (int i = 0; i < 5; ++i) EXPECT_EQ(post("/api/login", R"({"token":"guess"})").status, 401);
  auto limited = post("/api/login", json{{"token", tokens_.admin.token}}.dump());
  EXPECT_EQ(limited.status, 429) << limited.body;
  EXPECT_GE(std::stoi(limited.headers["retry-after"]), 1);
  EXPECT_NE(json::parse(limited.body)["error"].get<std::string>().find("failed sign-ins from 127.0.0.1"), std::string::npos);
  EXPECT_EQ(get("/api/read", bearer(tokens_.admin.token)).status, 429);  // a bearer token is a sign-in too
  EXPECT_EQ(get("/api/open").status, 200);                               // open routes without credentials serve
}

TEST_F(auth_server_test, AHostNotInTheAllowlistIs421EvenWithAValidToken) {
  // DNS rebinding: attacker.example resolves to 127.0.0.1; its page's requests name it in Host and Origin.
  const std::string rebound = "Host: attacker.example:" + std::to_string(port()) + "\r\nOrigin: http://attacker.example:" +
                              std::to_string(port()) + "\r\n";
  test::tcp_client client(port());
  client.send_all("POST /api/act HTTP/1.1\r\n" + rebound + bearer(tokens_.operator_.token) +
                  "Content-Length: 2\r\nConnection: close\r\n\r\n{}");
  auto reply = test::read_response(client);
  EXPECT_EQ(reply.status, 421);
  const std::string error = json::parse(reply.body)["error"];
  EXPECT_EQ(error.rfind("host: expected one of localhost, 127.0.0.1 (port ", 0), 0u) << error;
  EXPECT_NE(error.find("got 'attacker.example:"), std::string::npos) << error;
  test::tcp_client ws(port());
  ws.send_all("GET /ws HTTP/1.1\r\n" + rebound +
              "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
              "Sec-WebSocket-Version: 13\r\n\r\n");
  EXPECT_EQ(test::read_response(ws).status, 421);
  EXPECT_EQ(get("/api/open").status, 200);
  bool audited = false;
  for (const auto& a : audit()) audited = audited || (a.status == 421 && a.path == "/api/act");
  EXPECT_TRUE(audited);
}

TEST_F(auth_server_test, TheWebSocketSendsNothingBeforeItsClientSignsIn) {
  // By a first message.
  ws_client first(port());
  ASSERT_TRUE(first.upgraded()) << first.handshake();
  EXPECT_FALSE(first.receive(300ms)) << "a frame before the sign-in";
  first.send(json{{"auth", tokens_.viewer.token}}.dump());
  EXPECT_EQ(json::parse(*first.receive_text()), (json{{"type", "auth"}, {"role", "viewer"}, {"token_id", tokens_.viewer.id}}));
  EXPECT_EQ(*first.receive_text(), R"({"type":"hello"})");
  server_->broadcast(R"({"type":"status"})");
  EXPECT_EQ(*first.receive_text(), R"({"type":"status"})");
  // By the session cookie on the upgrade.
  auto login = post("/api/login", json{{"token", tokens_.admin.token}}.dump());
  const std::string set_cookie = login.headers["set-cookie"];
  ws_client by_cookie(port(), 0, "Cookie: " + set_cookie.substr(0, set_cookie.find(';')) + "\r\n");
  ASSERT_TRUE(by_cookie.upgraded());
  EXPECT_EQ(*by_cookie.receive_text(), R"({"type":"hello"})");
  // Never by a token in the URL: that client is still not signed in.
  test::tcp_client in_url(port());
  in_url.send_all("GET /ws?auth=" + tokens_.admin.token + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port()) +
                  "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                  "Sec-WebSocket-Version: 13\r\n\r\n");
  ASSERT_TRUE(in_url.fill_until("\r\n\r\n", 5000ms));
  EXPECT_EQ(in_url.buffer().rfind("HTTP/1.1 101", 0), 0u);
  in_url.buffer().erase(0, in_url.buffer().find("\r\n\r\n") + 4);
  EXPECT_FALSE(in_url.fill(1, 300ms)) << "a token in the URL signed a client in";
}

TEST_F(auth_server_test, AWebSocketThatDoesNotSignInOrIsRevokedIsClosedWith1008) {
  ws_client pinging(port());
  pinging.send(R"({"type":"ping"})");
  auto error = pinging.receive_text();
  ASSERT_TRUE(error);
  EXPECT_NE(json::parse(*error)["error"].get<std::string>().find("auth: expected {\"auth\": \"<token>\"}"), std::string::npos)
      << *error;
  auto close = pinging.receive();
  ASSERT_TRUE(close);
  EXPECT_EQ(close->opcode, ws_opcode::close);
  EXPECT_EQ(close->close_code(), 1008);

  ws_client wrong(port());
  wrong.send(R"({"auth":"guess"})");
  EXPECT_NE(wrong.receive_text()->find("token: expected a valid token"), std::string::npos);
  EXPECT_EQ(wrong.receive()->close_code(), 1008);

  ws_client viewer(port());
  viewer.send(json{{"auth", tokens_.viewer.token}}.dump());
  ASSERT_TRUE(viewer.receive_text());  // auth
  ASSERT_TRUE(viewer.receive_text());  // hello
  revoke_token(tokens_.file, tokens_.viewer.id);
  // Broadcasts until the revocation is seen (the file is re-read at most every 500 ms,
  // the client checked at most once a second): bounded in count and time.
  bool closed = false;
  for (int i = 0; i < 100 && !closed; ++i) {
    server_->broadcast(R"({"type":"status"})");
    for (auto f = viewer.receive(50ms); f; f = viewer.receive(50ms)) {
      if (f->opcode == ws_opcode::close) {
        EXPECT_EQ(f->close_code(), 1008);
        closed = true;
        break;
      }
    }
  }
  EXPECT_TRUE(closed) << "a revoked token's WebSocket stayed open";
  bool audited = false;
  for (const auto& a : audit()) audited = audited || (a.method == "WS" && a.status == 401);
  EXPECT_TRUE(audited);
}

TEST_F(auth_server_test, TheAuditHookSeesActionsAndRefusalsByTokenIdNeverByToken) {
  post("/api/act", "{}", bearer(tokens_.operator_.token));
  post("/api/act", "{}", bearer(tokens_.viewer.token));
  get("/api/read", bearer(tokens_.viewer.token));  // a read that is allowed: not audited
  get("/api/secrets");
  post("/api/login", json{{"token", tokens_.admin.token}}.dump());
  const auto a = audit();
  ASSERT_EQ(a.size(), 4u);
  EXPECT_EQ(a[0].token_id, tokens_.operator_.id);
  EXPECT_EQ(a[0].level, role::operator_);
  EXPECT_EQ(a[0].method, "POST");
  EXPECT_EQ(a[0].path, "/api/act");
  EXPECT_EQ(a[0].status, 202);
  EXPECT_EQ(a[0].client_address, "127.0.0.1");
  EXPECT_EQ(a[0].utc.size(), 20u);
  EXPECT_EQ(a[1].status, 403);
  EXPECT_EQ(a[2].status, 401);
  EXPECT_EQ(a[2].token_id, "");
  EXPECT_EQ(a[3].path, "/api/login");
  for (const auto& r : a) {
    for (const auto* t : {&tokens_.viewer, &tokens_.operator_, &tokens_.admin}) {
      EXPECT_EQ(r.path.find(t->token), std::string::npos);
      EXPECT_EQ(r.token_id.find(t->token), std::string::npos);
    }
  }
}

TEST(auth_server, AnOpenServerBeyondLoopbackIsRefusedAndAServerWithTokensIsNot) {
  server_options o;
  o.port = 0;
  o.address = "0.0.0.0";
  try {
    server s(o);
    FAIL() << "an open server on 0.0.0.0 was built";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("address: expected a loopback address"), std::string::npos) << e.what();
  }
  token_set t;
  o.auth.tokens_file = t.file;
  server with_tokens(o);
  with_tokens.start();
  EXPECT_EQ(http_exchange(with_tokens.port(), "GET", "/api/session").status, 200);
  o.auth.tokens_file = temp_path("missing.json");
  EXPECT_THROW(server{o}, std::invalid_argument);
}

TEST(tls_server, ServesHttpsAndWssWithASelfSignedCertificateAndASecureCookie) {
  const std::string cert = temp_path("cert.pem"), key = temp_path("key.pem");
  test::make_self_signed_certificate(cert, key);
  token_set t;
  server_options o;
  o.port = 0;
  o.auth.tokens_file = t.file;
  o.tls_cert_file = cert;
  o.tls_key_file = key;
  server s(o);
  s.route("GET", "/api/read", [](const http_request& r) { return http_reply{200, json{{"by", r.who.token_id}}.dump()}; });
  s.on_ws_connect([] { return std::string(R"({"type":"hello"})"); });
  s.start();
  const std::string host = "Host: 127.0.0.1:" + std::to_string(s.port()) + "\r\n";
  {
    test::tls_client c(s.port(), cert);  // verifies the chain and the name 127.0.0.1
    EXPECT_TRUE(c.protocol() == "TLSv1.3" || c.protocol() == "TLSv1.2") << c.protocol();
    c.send_all("GET /api/read HTTP/1.1\r\n" + host + bearer(t.viewer.token) + "\r\n");
    auto r = c.read_response();
    EXPECT_EQ(r.status, 200);
    EXPECT_EQ(json::parse(r.body)["by"], t.viewer.id);
    c.send_all("POST /api/login HTTP/1.1\r\n" + host + "Content-Length: " +
               std::to_string(json{{"token", t.viewer.token}}.dump().size()) + "\r\n\r\n" +
               json{{"token", t.viewer.token}}.dump());
    auto login = c.read_response();
    EXPECT_EQ(login.status, 200);
    EXPECT_NE(login.headers["set-cookie"].find("; Secure"), std::string::npos) << login.headers["set-cookie"];
  }
  {
    test::tls_client c(s.port(), cert);
    c.send_all("GET /ws HTTP/1.1\r\n" + host + bearer(t.viewer.token) +
               "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
               "Sec-WebSocket-Version: 13\r\n\r\n");
    ASSERT_TRUE(c.fill_until("\r\n\r\n", 0, 5000ms));
    EXPECT_EQ(c.buffer().rfind("HTTP/1.1 101", 0), 0u) << c.buffer();
    c.buffer().erase(0, c.buffer().find("\r\n\r\n") + 4);
    // {"type":"hello"}: one unmasked text frame of 16 bytes.
    ASSERT_TRUE(c.fill_until("", 2 + 16, 5000ms));
    EXPECT_EQ(static_cast<unsigned char>(c.buffer()[0]), 0x81);
    EXPECT_EQ(c.buffer().substr(2, 16), R"({"type":"hello"})");
  }
  // Plain HTTP to the TLS port gets no answer, and the server keeps serving TLS.
  test::tcp_client plain(s.port());
  plain.send_all("GET /api/read HTTP/1.1\r\n" + host + "\r\n");
  EXPECT_TRUE(plain.closed_within(6000ms));
  EXPECT_EQ(plain.buffer().find("HTTP/1.1"), std::string::npos);
  test::tls_client again(s.port(), cert);
  again.send_all("GET /api/session HTTP/1.1\r\n" + host + "\r\n");
  EXPECT_EQ(again.read_response().status, 200);
  // A key that is not the certificate's is refused at construction.
  const std::string other_cert = temp_path("cert2.pem"), other_key = temp_path("key2.pem");
  test::make_self_signed_certificate(other_cert, other_key);
  o.tls_key_file = other_key;
  try {
    server bad(o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tls_key_file"), std::string::npos) << e.what();
  }
  for (const auto& f : {cert, key, other_cert, other_key}) std::filesystem::remove(f);
}

}  // namespace
}  // namespace relayrig::web
