# tests/dashboard: the JSON of dashboard/frames.hpp and of a running back end
# against the tables of docs/web.md, parsed from the document itself.
add_executable(test_web_contract test_web_contract.cpp)
target_link_libraries(test_web_contract PRIVATE relayrig_dashboard relayrig_web GTest::gtest_main)
target_compile_definitions(test_web_contract PRIVATE RELAYRIG_WEB_DOC="${CMAKE_SOURCE_DIR}/docs/web.md")
gtest_discover_tests(test_web_contract)

# Crosses processes over the real UDP multicast provider (./rig.sh test runs it
# in a private network namespace).
add_executable(test_web_contract_over_bus test_web_contract_over_bus.cpp)
target_link_libraries(test_web_contract_over_bus PRIVATE relayrig_dashboard relayrig_web GTest::gtest_main)
target_include_directories(test_web_contract_over_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_web_contract_over_bus PRIVATE RELAYRIG_WEB_DOC="${CMAKE_SOURCE_DIR}/docs/web.md"
                                                              RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>"
                                                              RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(test_web_contract_over_bus plantsim rig)
gtest_discover_tests(test_web_contract_over_bus PROPERTIES TIMEOUT 90)

# Accounts and roles: every route of the back end x every kind of caller, the
# WebSocket's sign-in, bad input (the back end's bus listener on udpm: ./rig.sh
# test runs it in a private network namespace).
add_executable(test_auth_matrix test_auth_matrix.cpp)
target_link_libraries(test_auth_matrix PRIVATE relayrig_dashboard relayrig_web GTest::gtest_main)
target_include_directories(test_auth_matrix PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_auth_matrix PRIVATE RELAYRIG_WEB_DOC="${CMAKE_SOURCE_DIR}/docs/web.md")
gtest_discover_tests(test_auth_matrix PROPERTIES TIMEOUT 60)

# rig token and rig serve --tokens as processes; the emergency stop during a relay
# test with plantsim, rig ctrl and rig serve over udpm (about 5 s: the stop's
# figures are printed and kept as test properties).
foreach(name test_serve_auth test_emergency_stop)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE relayrig_bus relayrig_web nlohmann_json::nlohmann_json GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>" RELAYRIG_RIG="$<TARGET_FILE:rig>")
  add_dependencies(${name} plantsim rig)
  if(name STREQUAL "test_emergency_stop")
    # Serial: in fresh-clone runs where its two cases ran at once (each with its own lockstep rig,
    # rig serve and, in one, rig tune), a stop's HTTP answer twice missed the client's 5 s bound.
    gtest_discover_tests(${name} PROPERTIES TIMEOUT 90 RUN_SERIAL TRUE)
  else()
    gtest_discover_tests(${name} PROPERTIES TIMEOUT 90)
  endif()
endforeach()

# A cascade started over REST: three stages, three runs (the back end here, plantsim and rig ctrl on the bus).
add_executable(test_cascade_over_rest test_cascade_over_rest.cpp)
target_link_libraries(test_cascade_over_rest PRIVATE relayrig_dashboard relayrig_web GTest::gtest_main)
target_include_directories(test_cascade_over_rest PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_cascade_over_rest PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>"
                                                          RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(test_cascade_over_rest plantsim rig)
gtest_discover_tests(test_cascade_over_rest PROPERTIES TIMEOUT 180 RUN_SERIAL TRUE)  # a lockstep rig of its own (see tests/rig)

# rig demo yields to a user's campaign started over REST (rig demo with its own plantsim and rig ctrl, about 30 s).
add_executable(test_demo_yields test_demo_yields.cpp)
target_link_libraries(test_demo_yields PRIVATE relayrig_web nlohmann_json::nlohmann_json GTest::gtest_main)
target_include_directories(test_demo_yields PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_demo_yields PRIVATE RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(test_demo_yields plantsim rig)
gtest_discover_tests(test_demo_yields PROPERTIES TIMEOUT 150 RUN_SERIAL TRUE)  # a lockstep rig of its own
