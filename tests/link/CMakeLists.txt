# The firmware link (firmware/link/): contract, framing, lockstep and bridge in one process; the
# zero-allocation proof; fw-udp and `rig bridge` against plantsim and `rig tune` as separate
# processes over the real udpm bus and pseudo-terminals (./rig.sh test runs them in a private
# network namespace).
add_executable(test_link test_link_contract.cpp test_lcm_datagram.cpp test_serial_frame.cpp test_fw_link.cpp
                         test_bridge.cpp test_host_io.cpp)
target_link_libraries(test_link PRIVATE relayrig_fwlink_host relayrig_bus GTest::gtest_main)
target_include_directories(test_link PRIVATE ${CMAKE_SOURCE_DIR}/tests)
gtest_discover_tests(test_link)

add_executable(test_link_allocations test_link_allocations.cpp)
target_link_libraries(test_link_allocations PRIVATE relayrig_fwlink_host relayrig_alloc_counter GTest::gtest_main)
target_include_directories(test_link_allocations PRIVATE ${CMAKE_SOURCE_DIR}/tests)
gtest_discover_tests(test_link_allocations)

add_executable(test_link_over_bus test_fw_udp_over_bus.cpp test_serial_bridge.cpp)
target_link_libraries(test_link_over_bus PRIVATE relayrig_fwlink_host relayrig_rig GTest::gtest_main)
target_include_directories(test_link_over_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_link_over_bus PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>"
                                                      RELAYRIG_RIG="$<TARGET_FILE:rig>"
                                                      RELAYRIG_FW_UDP="$<TARGET_FILE:fw-udp>")
add_dependencies(test_link_over_bus plantsim rig fw-udp)
gtest_discover_tests(test_link_over_bus PROPERTIES TIMEOUT 120)

# Benchmark (not a test): what the link costs per 80 us period, docs/real-dsp.md "Timing".
if(RELAYRIG_BUILD_BENCHMARKS)
  add_executable(bench_link bench_link.cpp)
  target_link_libraries(bench_link PRIVATE relayrig_fwlink benchmark::benchmark)
  target_include_directories(bench_link PRIVATE ${CMAKE_SOURCE_DIR}/tests)
endif()

# Freestanding: what the link takes from the C library (not in sanitizer builds, which add their own).
if(NOT RELAYRIG_SANITIZE)
  add_test(NAME FwLinkLibrary.NeedsOnlyTheStringFunctionsOfTheCLibrary
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_symbols.sh ${CMAKE_NM} $<TARGET_FILE:relayrig_fwlink>
                   $<TARGET_FILE:relayrig_fwlink_types>)
endif()
