#include "dashboard/history_view.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>

#include "rig/accept/history.hpp"

namespace relayrig::dashboard {

web::http_reply history_route(const store::run_store& store, const web::http_request& r) {
  using json = nlohmann::json;
  const std::string prefix = "/api/history";
  if (r.path == prefix) return {200, json{{"suites", store.acceptance_suites()}}.dump(), "application/json"};
  const std::string suite = r.path.substr(prefix.size() + 1);  // after "/api/history/"
  const auto suites = store.acceptance_suites();
  if (std::find(suites.begin(), suites.end(), suite) == suites.end())
    return {404, web::json_error("suite: expected one of the suites with results (GET /api/history), got '" + suite + "'"),
            "application/json"};
  return {200, rig::accept::history_json(suite, store.acceptance_results(suite)).dump(), "application/json"};
}

}  // namespace relayrig::dashboard
