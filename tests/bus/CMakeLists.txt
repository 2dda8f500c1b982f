add_executable(bus_test_peer bus_test_peer.cpp)
target_link_libraries(bus_test_peer PRIVATE relayrig_bus)

add_executable(test_bus test_codec.cpp test_lockstep_rules.cpp test_heartbeat.cpp test_two_process.cpp
                        test_udp_bus.cpp test_scenario_json.cpp test_bus_auth.cpp)
find_package(OpenSSL 3 REQUIRED)
target_link_libraries(test_bus PRIVATE relayrig_bus relayrig_fwlink_posix GTest::gtest_main nlohmann_json::nlohmann_json
                      OpenSSL::Crypto)
target_include_directories(test_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_bus PRIVATE RELAYRIG_BUS_TEST_PEER="$<TARGET_FILE:bus_test_peer>")
add_dependencies(test_bus bus_test_peer)
gtest_discover_tests(test_bus DISCOVERY_TIMEOUT 30)

add_executable(test_bus_allocations test_codec_allocations.cpp test_lockstep_allocations.cpp)
target_link_libraries(test_bus_allocations PRIVATE relayrig_bus relayrig_alloc_counter GTest::gtest_main)
target_include_directories(test_bus_allocations PRIVATE ${CMAKE_SOURCE_DIR}/tests)
gtest_discover_tests(test_bus_allocations)

# Benchmark command (not a test): scripts/bench.sh runs it in a private network namespace.
add_executable(bench_lockstep bench_lockstep.cpp)
target_link_libraries(bench_lockstep PRIVATE relayrig_bus)
target_include_directories(bench_lockstep PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(bench_lockstep PRIVATE RELAYRIG_BUS_TEST_PEER="$<TARGET_FILE:bus_test_peer>")
add_dependencies(bench_lockstep bus_test_peer)

add_executable(test_codec_fuzz test_codec_fuzz.cpp)
target_link_libraries(test_codec_fuzz PRIVATE relayrig_bus relayrig_firmware GTest::gtest_main)
target_include_directories(test_codec_fuzz PRIVATE ${CMAKE_SOURCE_DIR}/tests)
gtest_discover_tests(test_codec_fuzz)

# The physical limit of the bus here: raw UDP vs LCM udpm, blocking vs busy-poll
# (scripts/bench.sh; docs/realtime.md).
add_executable(bench_bus_floor bench_bus_floor.cpp)
target_link_libraries(bench_bus_floor PRIVATE relayrig_bus lcm::lcm)
