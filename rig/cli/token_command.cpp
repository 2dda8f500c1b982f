// rig token: the tokens of the dashboard's accounts (web/tokens.hpp; docs/deploy.md, "Tokens").
//   rig token add --role viewer|operator|admin --tokens FILE   prints the new token, and nothing else, on stdout
//   rig token list --tokens FILE                               ids, roles and times as JSON, never a token
//   rig token revoke ID --tokens FILE                          a running rig serve refuses it within a second
// The file keeps only each token's SHA-256 (mode 0600): a token lost is replaced, never recovered.
#include <cstdio>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "cli/entry.hpp"
#include "rig/cli/commands.hpp"
#include "web/tokens.hpp"

namespace relayrig::rig::cli {
namespace {

struct token_flags {
  std::string tokens_file;
  std::string role;
  std::string id;
};

// A tokens file that cannot be used is bad input of --tokens.
template <class F>
auto on_tokens_file(F body) {
  try {
    return body();
  } catch (const std::invalid_argument& e) {
    throw relayrig::cli::usage_error("--tokens", e.what());
  }
}

}  // namespace

void add_token_command(CLI::App& app) {
  auto f = std::make_shared<token_flags>();
  auto* token = app.add_subcommand("token", "Add, list and revoke the dashboard's access tokens");
  token->require_subcommand(1);

  auto* add = token->add_subcommand("add", "Make a token of a role; prints it once (the file keeps its hash)");
  add->add_option("--role", f->role, "viewer (reads), operator (also runs campaigns) or admin (also the audit log)")
      ->required()
      ->check(CLI::IsMember({"viewer", "operator", "admin"}).description(""));
  add->add_option("--tokens", f->tokens_file, "tokens file (created with mode 0600 if absent)")->required();
  add->callback([f] {
    const auto added = on_tokens_file([&] { return web::add_token(f->tokens_file, *web::role_of_name(f->role)); });
    std::printf("%s\n", added.token.c_str());
    spdlog::info("token {} ({}) added to {}; it is shown only now", added.id, f->role, f->tokens_file);
  });

  auto* list = token->add_subcommand("list", "The tokens of a file by id and role (never their values)");
  list->add_option("--tokens", f->tokens_file, "tokens file")->required();
  list->callback([f] {
    const auto records = on_tokens_file([&] { return web::read_tokens_file(f->tokens_file); });
    nlohmann::json tokens = nlohmann::json::array();
    for (const auto& r : records)
      tokens.push_back({{"id", r.id},
                        {"role", web::role_name(r.level)},
                        {"created_utc", r.created_utc},
                        {"revoked_utc", r.revoked_utc.empty() ? nlohmann::json(nullptr) : nlohmann::json(r.revoked_utc)}});
    std::printf("%s\n", nlohmann::json{{"tokens_file", f->tokens_file}, {"tokens", tokens}}.dump(2).c_str());
  });

  auto* revoke = token->add_subcommand("revoke", "Revoke a token by its id (rig token list)");
  revoke->add_option("id", f->id, "token id, e.g. t-1a2b3c4d")->required();
  revoke->add_option("--tokens", f->tokens_file, "tokens file")->required();
  revoke->callback([f] {
    if (!on_tokens_file([&] { return web::revoke_token(f->tokens_file, f->id); }))
      throw relayrig::cli::usage_error("ID", "expected the id of a token of " + f->tokens_file +
                                                 " (rig token list), got '" + f->id + "'");
    std::printf("%s\n", nlohmann::json{{"revoked", f->id}, {"tokens_file", f->tokens_file}}.dump(2).c_str());
  });
}

}  // namespace relayrig::rig::cli
