#pragma once
// The regression trend of the acceptance suites (rig history, docs/accept.md) for
// the dashboard: GET /api/history lists the suites the store has results of, GET
// /api/history/<suite> serves rig::accept::history_json of one (the document
// `rig history SUITE --json` prints). docs/web.md: rest/suites, rest/history.
#include "store/run_store.hpp"
#include "web/server.hpp"

namespace relayrig::dashboard {

web::http_reply history_route(const store::run_store& store, const web::http_request& r);

}  // namespace relayrig::dashboard
