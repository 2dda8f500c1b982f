# tests/web: relayrig_web against a plain-socket client (no second Beast
# translation unit), and the dashboard in headless Chromium.
find_package(OpenSSL 3 REQUIRED)  # the TLS test's client and certificate
add_executable(test_web test_http.cpp test_websocket.cpp test_limits.cpp test_auth.cpp)
target_link_libraries(test_web PRIVATE relayrig_web nlohmann_json::nlohmann_json GTest::gtest_main OpenSSL::SSL
                                       OpenSSL::Crypto)
target_include_directories(test_web PRIVATE ${CMAKE_SOURCE_DIR}/tests)
gtest_discover_tests(test_web DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 60)

# The dashboard with fixture data (a stand-in for `rig serve`), and its test in
# headless Chromium via playwright-core from web/node_modules. Skipped (exit 77)
# only when web/node_modules is absent.
add_executable(dashboard_fixture_server dashboard_fixture_server.cpp)
target_link_libraries(dashboard_fixture_server PRIVATE relayrig_web relayrig_dashboard_views relayrig_store relayrig_rig)

find_program(RELAYRIG_NODE node)
if(RELAYRIG_NODE)
  add_test(NAME web_dashboard_renders_fixture_data_in_headless_chromium
    COMMAND ${RELAYRIG_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/dashboard_test.mjs
            --server $<TARGET_FILE:dashboard_fixture_server>
            --node-modules ${CMAKE_SOURCE_DIR}/web/node_modules
            --doc ${CMAKE_SOURCE_DIR}/docs/web.md
            --out ${CMAKE_BINARY_DIR}/tests/web)
  # Alone: its page waits are bounded (10 s), and a headless Chromium beside the
  # cross-process tests on two cores can miss them.
  set_tests_properties(web_dashboard_renders_fixture_data_in_headless_chromium PROPERTIES
    SKIP_RETURN_CODE 77 TIMEOUT 120 RUN_SERIAL TRUE)

  # The dashboard end to end against a real rig: plantsim (PMSM), rig ctrl and rig serve --tokens as processes
  # over udpm (./rig.sh test runs CTest in a private network namespace), the page in headless Chromium: a
  # viewer refused, an operator's cascade from the form, the design picker, the emergency stop (about 40 s).
  add_test(NAME web_dashboard_runs_a_cascade_and_the_emergency_stop_on_a_real_rig_in_headless_chromium
    COMMAND ${RELAYRIG_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/rig_e2e_test.mjs
            --rig $<TARGET_FILE:rig> --plantsim $<TARGET_FILE:plantsim>
            --node-modules ${CMAKE_SOURCE_DIR}/web/node_modules
            --doc ${CMAKE_SOURCE_DIR}/docs/web.md
            --out ${CMAKE_BINARY_DIR}/tests/web)
  # Alone: a lockstep rig of its own and a headless Chromium (as the fixture test above).
  set_tests_properties(web_dashboard_runs_a_cascade_and_the_emergency_stop_on_a_real_rig_in_headless_chromium PROPERTIES
    SKIP_RETURN_CODE 77 TIMEOUT 180 RUN_SERIAL TRUE)

  # The check ./rig.sh setup runs of the machine's Node.js against web/package-lock.json.
  add_test(NAME web_setup_check_refuses_a_node_outside_the_pinned_engines
    COMMAND ${RELAYRIG_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/check_pins_test.mjs
            --script ${CMAKE_SOURCE_DIR}/web/check_pins.cjs)
  # Nine short node processes: a second or less each, more on a loaded machine.
  set_tests_properties(web_setup_check_refuses_a_node_outside_the_pinned_engines PROPERTIES TIMEOUT 120)
endif()

# /ws against an independent client: Debian's python3-websockets (on /usr/bin/python3;
# the python3 first on PATH may lack it).
if(EXISTS /usr/bin/python3)
  add_test(NAME web_ws_conforms_for_a_python_websockets_client
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/ws_client_test.py $<TARGET_FILE:dashboard_fixture_server>)
  set_tests_properties(web_ws_conforms_for_a_python_websockets_client PROPERTIES TIMEOUT 90)
endif()

# Benchmark (not a test): the dashboard server under load, 100 /ws clients during a
# campaign, a client that never reads, GET /api/runs per second (docs/web.md, "Load";
# scripts/bench-ws-load.sh). A Beast client: the second Beast translation unit of the
# project (about 60 s of CPU to compile here), so only with the benchmarks.
if(RELAYRIG_BUILD_BENCHMARKS)
  add_executable(bench_ws_load bench_ws_load.cpp)
  target_link_libraries(bench_ws_load PRIVATE relayrig_web Boost::headers nlohmann_json::nlohmann_json Threads::Threads)
  target_include_directories(bench_ws_load PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  target_compile_definitions(bench_ws_load PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>" RELAYRIG_RIG="$<TARGET_FILE:rig>")
  add_dependencies(bench_ws_load plantsim rig)
endif()
