// `rig token` and `rig serve --tokens` as separate processes: the token printed
// once and stored only as a hash, bad flags naming the flag and its value (exit
// 2), a bind beyond loopback refused without tokens and served with them, a
// DNS-rebinding request refused, a revocation seen by a running server, and no
// token in plain text in the tokens file, the store (the audit log), stdout or
// the log on stderr. ./rig.sh test runs it in a private network namespace.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "support/child_process.hpp"
#include "web/socket_client.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;
using relayrig::testing::child_process;

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("relayrig_serve_" + std::to_string(::getpid()) + "_" + name)).string();
}

std::string file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// rig with `args`, stdout kept; stderr into `log` ("" = merged into stdout).
child_process rig(std::vector<std::string> args, const std::string& log = "") {
  std::vector<std::string> argv{"/bin/sh", "-c", "exec \"$0\" \"$@\" 2>" + (log.empty() ? std::string("&1") : "'" + log + "'"),
                                RELAYRIG_RIG};
  argv.insert(argv.end(), args.begin(), args.end());
  return child_process(argv);
}

// Runs rig to its end: {exit code, output}.
std::pair<int, std::string> run_rig(std::vector<std::string> args, const std::string& log = "") {
  child_process p = rig(std::move(args), log);
  const int code = p.wait(10s);
  return {code, p.output()};
}

class ServeAuth : public ::testing::Test {
 protected:
  ~ServeAuth() override {
    for (const auto& f : {tokens, tokens + ".lock", store, store + "-wal", store + "-shm", log})
      std::filesystem::remove(f);
  }
  std::string add(const std::string& role) {
    const auto [code, out] = run_rig({"token", "add", "--role", role, "--tokens", tokens}, log);
    EXPECT_EQ(code, 0) << out;
    return out.substr(0, out.find('\n'));
  }
  const std::string tokens = temp_path("tokens.json");
  const std::string store = temp_path("runs.sqlite");
  const std::string log = temp_path("serve.log");
  // The test runs in its own network namespace: a port of its own.
  const unsigned short port = static_cast<unsigned short>(30000 + ::getpid() % 20000);
};

TEST_F(ServeAuth, TokenAddPrintsOnlyTheTokenAndTheFileKeepsItsHashWithMode0600) {
  const auto [code, out] = run_rig({"token", "add", "--role", "operator", "--tokens", tokens}, log);
  ASSERT_EQ(code, 0) << out << file_bytes(log);
  EXPECT_TRUE(std::regex_match(out, std::regex("[A-Za-z0-9_-]{43}\n"))) << "stdout: '" << out << "'";
  const std::string token = out.substr(0, 43);
  struct stat st {};
  ASSERT_EQ(::stat(tokens.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  EXPECT_EQ(file_bytes(tokens).find(token), std::string::npos);
  EXPECT_EQ(file_bytes(log).find(token), std::string::npos);
  add("viewer");
  const auto [list_code, list_out] = run_rig({"token", "list", "--tokens", tokens}, log);
  ASSERT_EQ(list_code, 0);
  const json list = json::parse(list_out);
  ASSERT_EQ(list["tokens"].size(), 2u);
  EXPECT_EQ(list["tokens"][0]["role"], "operator");
  EXPECT_EQ(list["tokens"][1]["role"], "viewer");
  EXPECT_TRUE(list["tokens"][0]["revoked_utc"].is_null());
  EXPECT_EQ(list_out.find(token), std::string::npos);
  const std::string id = list["tokens"][0]["id"];
  const auto [revoke_code, revoke_out] = run_rig({"token", "revoke", id, "--tokens", tokens}, log);
  EXPECT_EQ(revoke_code, 0) << revoke_out;
  EXPECT_TRUE(json::parse(run_rig({"token", "list", "--tokens", tokens}, log).second)["tokens"][0]["revoked_utc"].is_string());
}

TEST_F(ServeAuth, BadFlagsNameTheFlagAndTheValueAndExitTwo) {
  const std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>> cases{
      {{"token", "add", "--role", "root", "--tokens", tokens}, {"--role", "root"}},
      {{"token", "add", "--tokens", tokens}, {"--role: required"}},
      {{"token", "list", "--tokens", temp_path("absent.json")}, {"--tokens", "absent.json"}},
      {{"token", "revoke", "t-00000000", "--tokens", tokens}, {"ID", "t-00000000"}},
      {{"serve", "--address", "0.0.0.0", "--port", std::to_string(port), "--store", store}, {"--address", "0.0.0.0"}},
      {{"demo", "--address", "192.168.7.7", "--store", store}, {"--address", "192.168.7.7"}},
      {{"serve", "--tokens", temp_path("absent.json"), "--store", store}, {"--tokens", "absent.json"}},
      {{"serve", "--tls-cert", "cert.pem", "--store", store}, {"--tls-key"}},
      {{"serve", "--max-ws-clients", "0", "--store", store}, {"--max-ws-clients", "0"}},
      {{"demo", "--max-ws-per-address", "many", "--store", store}, {"--max-ws-per-address", "many"}},
  };
  add("viewer");  // a file for the revoke case
  for (const auto& [args, named] : cases) {
    const auto [code, out] = run_rig(args);
    std::string line;
    for (const auto& a : args) line += a + " ";
    EXPECT_EQ(code, 2) << "rig " << line << "→ " << out;
    EXPECT_EQ(out.rfind("error: ", 0), 0u) << "rig " << line << "→ " << out;
    for (const auto& n : named) EXPECT_NE(out.find(n), std::string::npos) << "rig " << line << "→ " << out;
  }
  EXPECT_FALSE(std::filesystem::exists(store)) << "a refused rig serve opened its store";
}

TEST_F(ServeAuth, ServesBeyondLoopbackWithTokensRefusesRebindingAndNeverWritesATokenInClear) {
  const std::string viewer = add("viewer");
  const std::string admin = add("admin");
  // Every interface of this private namespace (only lo), with tokens.
  child_process serve = rig({"serve", "--address", "0.0.0.0", "--port", std::to_string(port), "--tokens", tokens,
                             "--store", store, "--lcm-url", relayrig::testing::test_lcm_url()},
                            log);
  const std::string as_viewer = "Authorization: Bearer " + viewer + "\r\n";
  std::string last;
  ASSERT_TRUE(web::test::eventually(
      [&] {
        try {
          return web::test::http_exchange(port, "GET", "/api/session").status == 200;
        } catch (const std::exception& e) {
          last = e.what();
          return false;
        }
      },
      15s))
      << "rig serve did not answer within 15 s: " << last << file_bytes(log);
  EXPECT_EQ(web::test::http_exchange(port, "GET", "/api/runs").status, 401);
  EXPECT_EQ(web::test::http_exchange(port, "GET", "/api/runs", "", as_viewer).status, 200);
  const auto login = web::test::http_exchange(port, "POST", "/api/login", json{{"token", admin}}.dump());
  EXPECT_EQ(login.status, 200);
  EXPECT_EQ(web::test::http_exchange(port, "POST", "/api/login", json{{"token", admin + "x"}}.dump()).status, 401);
  EXPECT_EQ(web::test::http_exchange(port, "POST", "/api/campaigns", "{}", as_viewer).status, 403);

  // DNS rebinding: Host and Origin of an attacker's name, with a valid token even.
  web::test::tcp_client client(port);
  client.send_all("POST /api/rigs/r1/disarm HTTP/1.1\r\nHost: attacker.example:" + std::to_string(port) +
                  "\r\nOrigin: http://attacker.example:" + std::to_string(port) + "\r\n" + as_viewer +
                  "Content-Length: 0\r\nConnection: close\r\n\r\n");
  const auto rebound = web::test::read_response(client);
  EXPECT_EQ(rebound.status, 421) << rebound.body;
  EXPECT_NE(json::parse(rebound.body)["error"].get<std::string>().find("host: expected one of"), std::string::npos);

  // A revocation reaches the running server (it re-reads the file at most every 500 ms).
  const json list = json::parse(run_rig({"token", "list", "--tokens", tokens}).second);
  EXPECT_EQ(run_rig({"token", "revoke", list["tokens"][0]["id"], "--tokens", tokens}).first, 0);
  EXPECT_TRUE(web::test::eventually(
      [&] { return web::test::http_exchange(port, "GET", "/api/runs", "", as_viewer).status == 401; }, 5s));

  const auto audit = web::test::http_exchange(port, "GET", "/api/audit", "", "Authorization: Bearer " + admin + "\r\n");
  EXPECT_EQ(audit.status, 200);
  EXPECT_GE(json::parse(audit.body)["audit"].size(), 5u) << audit.body;
  serve.terminate();
  EXPECT_EQ(serve.wait(10s), 0) << file_bytes(log);

  // Nowhere in plain text: the file, the store (audit log, WAL included), stdout, stderr.
  const std::string everywhere = file_bytes(tokens) + file_bytes(store) + file_bytes(store + "-wal") + serve.output() +
                                 file_bytes(log);
  EXPECT_NE(file_bytes(log).find("rig serve: [info] dashboard on http://0.0.0.0:"), std::string::npos) << file_bytes(log);
  for (const auto& t : {viewer, admin}) EXPECT_EQ(everywhere.find(t), std::string::npos) << "a token in clear";
}

}  // namespace
}  // namespace relayrig::dashboard
