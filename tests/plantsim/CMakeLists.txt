# plantsim tests: physical invariants of the models, the run-path pipeline, bad
# input, and (in its own binary, with a counting global allocator) zero heap
# allocations on the real-time path.
add_library(relayrig_plantsim_test_support INTERFACE)
target_include_directories(relayrig_plantsim_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})

add_executable(plantsim_physics_test physics_test.cpp)
target_link_libraries(plantsim_physics_test PRIVATE relayrig_plantsim relayrig_plantsim_test_support GTest::gtest_main)
gtest_discover_tests(plantsim_physics_test DISCOVERY_TIMEOUT 60)

add_executable(plantsim_input_test bad_input_test.cpp sensors_test.cpp)
target_link_libraries(plantsim_input_test PRIVATE relayrig_plantsim relayrig_plantsim_test_support GTest::gtest_main)
gtest_discover_tests(plantsim_input_test DISCOVERY_TIMEOUT 60)

# Own binary: the shared counting allocator replaces the global operator new/delete.
add_executable(plantsim_zero_allocation_test zero_allocation_test.cpp)
target_link_libraries(plantsim_zero_allocation_test PRIVATE relayrig_plantsim relayrig_plantsim_test_support
                      relayrig_alloc_counter GTest::gtest_main)
gtest_discover_tests(plantsim_zero_allocation_test DISCOVERY_TIMEOUT 60)

# The plant process's loop body against the emulated controller over udpm (in
# the private network namespace of ./rig.sh test).
add_executable(plantsim_loop_allocation_test loop_allocation_test.cpp)
target_link_libraries(plantsim_loop_allocation_test PRIVATE relayrig_plantsim relayrig_firmware_service
                      relayrig_alloc_counter GTest::gtest_main)
target_include_directories(plantsim_loop_allocation_test PRIVATE ${CMAKE_SOURCE_DIR}/tests)
gtest_discover_tests(plantsim_loop_allocation_test DISCOVERY_TIMEOUT 60)

# Injected faults (scenario_t.faults): each kind on the plant, and the refusals.
add_executable(plantsim_faults_test faults_test.cpp)
target_link_libraries(plantsim_faults_test PRIVATE relayrig_plantsim relayrig_plantsim_test_support GTest::gtest_main)
gtest_discover_tests(plantsim_faults_test DISCOVERY_TIMEOUT 60)

# Injected faults across processes: plantsim and rig ctrl over udpm (private network namespace).
add_executable(plantsim_faults_over_bus_test faults_over_bus_test.cpp)
target_link_libraries(plantsim_faults_over_bus_test PRIVATE relayrig_bus GTest::gtest_main nlohmann_json::nlohmann_json)
target_include_directories(plantsim_faults_over_bus_test PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(plantsim_faults_over_bus_test PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>"
                                                                 RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(plantsim_faults_over_bus_test plantsim rig)
gtest_discover_tests(plantsim_faults_over_bus_test PROPERTIES TIMEOUT 60)
