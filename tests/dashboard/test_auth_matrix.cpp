// Accounts and roles of the dashboard: every route of the real back end (in this
// process, on 127.0.0.1, port 0, with a tokens file and a store holding one run)
// and the WebSocket, for each kind of caller — not signed in, viewer, operator,
// admin, a revoked token — by bearer token and by session cookie; every reply's
// JSON the shape docs/web.md documents; bad input answered with its status while
// the server keeps serving. The rig id of the emergency stop has no controller on
// the bus: its MODE_DISABLED is sent and not acknowledged (202).
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <set>

#include "dashboard/backend.hpp"
#include "support/child_process.hpp"
#include "web/socket_client.hpp"
#include "web/tokens.hpp"
#include "web_contract.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;
using test::web_contract;
using web::test::http_exchange;
using web::test::http_response;
using web::test::ws_client;

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("relayrig_matrix_" + std::to_string(::getpid()) + "_" + name)).string();
}

class AuthMatrix : public ::testing::Test {
 protected:
  AuthMatrix() {
    tokens["viewer"] = web::add_token(tokens_file, web::role::viewer);
    tokens["operator"] = web::add_token(tokens_file, web::role::operator_);
    tokens["admin"] = web::add_token(tokens_file, web::role::admin);
    tokens["revoked"] = web::add_token(tokens_file, web::role::admin);
    web::revoke_token(tokens_file, tokens["revoked"].id);
    run_id = store.begin_run({"c-1", rig, "scalar", "seed1-first-order", json::object()});
    const auto acceptance = store.begin_acceptance("ema-current-loops", "fw-1", json::object());
    store.add_acceptance_result(acceptance, {0, "current_d step", "current_d", rig, "fw-1", "2026-01-01T00:00:00Z",
                                             "passed", "", {{"overshoot_pct", 9.0}}});
    backend_options o;
    o.lcm_url = relayrig::testing::test_lcm_url();
    o.port = 0;
    o.auth.tokens_file = tokens_file;
    o.auth.max_failed_logins = 10000;  // the revoked token is presented on every route (the limit: tests/web)
    board = std::make_unique<backend>(o, store);
    board->start();
  }
  ~AuthMatrix() override {
    board->stop();
    std::filesystem::remove(tokens_file);
    std::filesystem::remove(tokens_file + ".lock");
  }

  // The headers that present a caller: nothing, a bearer token, or the cookie of a session.
  std::string credentials(const std::string& who, bool by_cookie) {
    if (who == "none") return "";
    const std::string& token = tokens.at(who).token;
    if (!by_cookie) return "Authorization: Bearer " + token + "\r\n";
    if (!cookies.count(who)) {
      const auto login = http_exchange(board->port(), "POST", "/api/login", json{{"token", token}}.dump());
      const std::string set_cookie = login.headers.count("set-cookie") ? login.headers.at("set-cookie") : "";
      // A revoked token gets no session: its "cookie" is one the server never made.
      cookies[who] = login.status == 200 ? set_cookie.substr(0, set_cookie.find(';')) : "relayrig_session=none";
    }
    return "Cookie: " + cookies[who] + "\r\n";
  }
  void conforms(const http_response& r, const std::string& shape, const std::string& what) {
    const json j = json::parse(r.body, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << what << ": " << r.body;
    const std::string table = r.status >= 400 ? "rest/error" : shape;
    for (const auto& p : contract.check(j, table)) ADD_FAILURE() << what << ": " << p << " in " << r.body;
  }

  const web_contract contract = web_contract::parse_file(RELAYRIG_WEB_DOC);
  const std::string rig = relayrig::testing::unique_rig_id("matrix");
  const std::string tokens_file = temp_path("tokens.json");
  std::map<std::string, web::added_token> tokens;
  std::map<std::string, std::string> cookies;
  store::run_store store{":memory:"};
  std::int64_t run_id = 0;
  std::unique_ptr<backend> board;
};

TEST_F(AuthMatrix, EveryRouteAnswersEachCallerAsItsRoleAllowsByTokenAndByCookie) {
  // The role each route needs, from docs/web.md's routes table.
  std::map<std::pair<std::string, std::string>, int> documented;  // (method, path) -> level
  const std::map<std::string, int> levels{{"none", 0}, {"viewer", 1}, {"operator", 2}, {"admin", 3}};
  for (const auto& row : contract.tables.at("routes").rows) {
    ASSERT_TRUE(levels.count(row[2])) << row[1] << ": role '" << row[2] << "'";
    documented[{row[0], row[1]}] = levels.at(row[2]);
  }
  struct route_case {
    std::string method, path, target, body, shape;
    int granted;  // the status when the role allows it
  };
  // 400 for a campaign an operator may start proves the role was granted (the body is refused after it);
  // 202 for the stop: no controller on the bus acknowledges it.
  const std::vector<route_case> routes{
      {"GET", "/api/health", "/api/health", "", "rest/health", 200},
      {"GET", "/api/session", "/api/session", "", "rest/session", 200},
      {"GET", "/", "/", "", "", 200},
      {"GET", "/api/rigs", "/api/rigs", "", "rest/rigs", 200},
      {"GET", "/api/runs", "/api/runs", "", "rest/runs", 200},
      {"GET", "/api/runs/<id>", "/api/runs/" + std::to_string(run_id), "", "rest/run", 200},
      {"GET", "/api/audit", "/api/audit", "", "rest/audit", 200},
      // 200 with a null region: the run has no point, so no fitted model (its region: test_web_contract).
      {"GET", "/api/runs/<id>/region", "/api/runs/" + std::to_string(run_id) + "/region", "", "rest/region", 200},
      // 404 for a design a viewer may read: the run has no point yet (its shapes: test_web_contract).
      {"GET", "/api/runs/<id>/designs/<point>/<design>", "/api/runs/" + std::to_string(run_id) + "/designs/0/0", "",
       "rest/design", 404},
      {"GET", "/api/runs/<id>/designs/<point>/<design>/gains", "/api/runs/" + std::to_string(run_id) + "/designs/0/0/gains",
       "", "", 404},
      {"GET", "/api/history", "/api/history", "", "rest/suites", 200},
      {"GET", "/api/history/<suite>", "/api/history/ema-current-loops", "", "rest/history", 200},
      {"POST", "/api/campaigns", "/api/campaigns", R"({"rig_id":")" + rig + R"(","loop":"no-such-loop"})",
       "rest/campaign_accepted", 400},
      {"POST", "/api/rigs/<id>/disarm", "/api/rigs/" + rig + "/disarm", "", "rest/disarm", 202},
      // 404 for the stop an operator may send: no campaign of that id runs (over the bus: test_emergency_stop).
      {"POST", "/api/campaigns/<id>/stop", "/api/campaigns/c-123/stop", "", "rest/stop", 404},
  };
  std::set<std::pair<std::string, std::string>> covered{{"GET", "/ws"}, {"POST", "/api/login"}, {"POST", "/api/logout"}};
  for (const bool by_cookie : {false, true}) {
    for (const auto& r : routes) {
      ASSERT_TRUE(documented.count({r.method, r.path})) << r.method << " " << r.path << " is not in docs/web.md's routes";
      covered.insert({r.method, r.path});
      const int needed = documented.at({r.method, r.path});
      for (const std::string who : {"none", "viewer", "operator", "admin", "revoked"}) {
        // A revoked token is refused everywhere by bearer; by cookie it never got a
        // session, so it is a caller not signed in.
        const int level = who == "revoked" ? 0 : levels.at(who);
        const int want = who == "revoked" && !by_cookie ? 401 : level >= needed ? r.granted : level == 0 ? 401 : 403;
        const std::string what = r.method + " " + r.target + " as " + who + (by_cookie ? " (cookie)" : " (bearer)");
        const auto reply = http_exchange(board->port(), r.method, r.target, r.body, credentials(who, by_cookie));
        EXPECT_EQ(reply.status, want) << what << ": " << reply.body;
        if (!r.shape.empty()) conforms(reply, r.shape, what);
        if (reply.status == 401) { EXPECT_EQ(reply.headers.count("www-authenticate"), 1u) << what; }
      }
    }
  }
  for (const auto& [route, level] : documented)
    EXPECT_TRUE(covered.count(route)) << route.first << " " << route.second << " is documented but not tested";
  // Login and logout for each caller.
  for (const std::string who : {"viewer", "operator", "admin", "revoked"}) {
    const auto login = http_exchange(board->port(), "POST", "/api/login", json{{"token", tokens.at(who).token}}.dump());
    EXPECT_EQ(login.status, who == "revoked" ? 401 : 200) << who << ": " << login.body;
    conforms(login, "rest/session", "login as " + who);
    if (login.status == 200) { EXPECT_EQ(json::parse(login.body)["role"], who); }
  }
  const auto logout = http_exchange(board->port(), "POST", "/api/logout", "{}", credentials("viewer", true));
  EXPECT_EQ(logout.status, 200);
  conforms(logout, "rest/session", "logout");
  EXPECT_EQ(http_exchange(board->port(), "GET", "/api/rigs", "", credentials("viewer", true)).status, 401);
}

TEST_F(AuthMatrix, TheWebSocketGreetsOnlyACallerSignedInByCookieOrFirstMessage) {
  for (const std::string who : {"none", "viewer", "operator", "admin", "revoked"}) {
    // By the first message.
    ws_client first(board->port());
    ASSERT_TRUE(first.upgraded()) << first.handshake();
    if (who != "none") first.send(json{{"auth", tokens.at(who).token}}.dump());
    else first.send(R"({"type":"ping"})");
    const auto reply = first.receive_text(5s);
    ASSERT_TRUE(reply) << who;
    const json j = json::parse(*reply);
    if (who == "none" || who == "revoked") {
      EXPECT_EQ(j["type"], "error") << who << ": " << *reply;
      for (const auto& p : contract.check(j, "ws/error")) ADD_FAILURE() << p;
      const auto close = first.receive(5s);
      ASSERT_TRUE(close) << who;
      EXPECT_EQ(close->close_code(), 1008) << who;
    } else {
      EXPECT_EQ(j["type"], "auth") << *reply;
      EXPECT_EQ(j["role"], who);
      for (const auto& p : contract.check(j, "ws/auth")) ADD_FAILURE() << p;
      const auto hello = json::parse(*first.receive_text(5s));
      EXPECT_EQ(hello["type"], "hello");
    }
    // By the session cookie on the upgrade.
    if (who == "none" || who == "revoked") continue;
    ws_client by_cookie(board->port(), 0, credentials(who, true));
    ASSERT_TRUE(by_cookie.upgraded());
    EXPECT_EQ(json::parse(*by_cookie.receive_text(5s))["type"], "hello") << who;
  }
}

TEST_F(AuthMatrix, BadInputIsAnsweredWithItsStatusAndTheServerKeepsServing) {
  const std::string op = credentials("operator", false);
  const std::string admin = credentials("admin", false);
  struct bad_case {
    std::string method, target, body;
    int status;
    std::string error_prefix;
  };
  const std::vector<bad_case> cases{
      {"POST", "/api/campaigns", "{not json", 400, "body: expected a JSON object"},
      {"POST", "/api/campaigns", "[1,2]", 400, "body: expected a JSON object"},
      {"POST", "/api/campaigns", R"({"rig_id":5})", 400, "rig_id"},
      {"POST", "/api/campaigns", R"({"rig_id":")" + rig + R"(","delays_samples":"3"})", 400, "delays_samples"},
      {"POST", "/api/login", R"({"token":["a"]})", 400, "token: expected a string"},
      {"POST", "/api/rigs/bad%20id/disarm", "", 400, "rig_id: expected 1-32 characters"},
      {"POST", "/api/rigs/" + rig + "/explode", "", 404, "path: expected POST /api/rigs/<rig_id>/disarm"},
      {"POST", "/api/campaigns/c-1/explode", "", 404, "path: expected POST /api/campaigns/<campaign_id>/stop"},
      {"POST", "/api/campaigns/c%201/stop", "", 400, "campaign_id: expected 1-64 characters"},
      {"POST", "/api/campaigns/c-1/stop", "", 404, "campaign c-1: not running on this dashboard"},
      {"GET", "/api/no-such-route", "", 404, "path: no route or file"},
      {"GET", "/api/runs/abc", "", 400, "run id: expected a positive integer"},
      {"GET", "/api/runs/999999", "", 404, "run 999999: no such run"},
      {"GET", "/api/audit?limit=0", "", 400, "limit: expected an integer in [1, 10000]"},
      {"DELETE", "/api/runs", "", 405, "method: /api/runs accepts GET"},
      {"GET", "/..%2f..%2fetc/passwd", "", 400, "path: expected a file path without"},
      {"GET", "/static/%2e%2e/secret", "", 400, "path: expected a file path without"},
      {"GET", "/%00", "", 400, "path"},
  };
  for (const auto& c : cases) {
    const auto reply = http_exchange(board->port(), c.method, c.target, c.body, c.target == "/api/audit?limit=0" ? admin : op);
    EXPECT_EQ(reply.status, c.status) << c.method << " " << c.target << ": " << reply.body;
    const json j = json::parse(reply.body, nullptr, false);
    ASSERT_TRUE(j.is_object()) << reply.body;
    EXPECT_EQ(j.value("error", "").rfind(c.error_prefix, 0), 0u) << c.method << " " << c.target << ": " << reply.body;
    EXPECT_EQ(http_exchange(board->port(), "GET", "/api/health").status, 200) << "after " << c.target;
  }
  // Oversize: refused after the header alone (the body is never read, so it is not sent).
  web::test::tcp_client client(board->port());
  client.send_all("POST /api/campaigns HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(board->port()) + "\r\n" + op +
                  "Expect: 100-continue\r\nContent-Length: " + std::to_string(70 * 1024) + "\r\n\r\n");
  const auto oversize = web::test::read_response(client);
  EXPECT_EQ(oversize.status, 413);
  EXPECT_EQ(json::parse(oversize.body)["error"], "body: expected at most 65536 bytes");
  EXPECT_EQ(http_exchange(board->port(), "GET", "/api/health").status, 200);
}

TEST_F(AuthMatrix, TheAuditLogNamesWhoDidWhatAndNeverHoldsAToken) {
  const std::string viewer = credentials("viewer", false);
  http_exchange(board->port(), "POST", "/api/rigs/" + rig + "/disarm", "", viewer);
  http_exchange(board->port(), "POST", "/api/campaigns", "{}", viewer);                    // 403
  http_exchange(board->port(), "GET", "/api/audit", "", credentials("revoked", false));  // 401
  const auto reply = http_exchange(board->port(), "GET", "/api/audit?limit=10", "", credentials("admin", false));
  ASSERT_EQ(reply.status, 200) << reply.body;
  conforms(reply, "rest/audit", "GET /api/audit");
  const json audit = json::parse(reply.body)["audit"];
  ASSERT_EQ(audit.size(), 3u) << audit.dump(2);
  // Newest first.
  EXPECT_EQ(audit[2]["token_id"], tokens["viewer"].id);
  EXPECT_EQ(audit[2]["role"], "viewer");
  EXPECT_EQ(audit[2]["method"], "POST");
  EXPECT_EQ(audit[2]["path"], "/api/rigs/" + rig + "/disarm");
  EXPECT_EQ(audit[2]["status"], 202);
  EXPECT_EQ(audit[2]["client"], "127.0.0.1");
  EXPECT_EQ(audit[1]["status"], 403);
  EXPECT_EQ(audit[0]["status"], 401);
  EXPECT_TRUE(audit[0]["token_id"].is_null());
  for (const auto& [who, t] : tokens) EXPECT_EQ(audit.dump().find(t.token), std::string::npos) << who;
}

}  // namespace
}  // namespace relayrig::dashboard
