# control/ tests: each element against an independent derivation (docs/control.md),
# and, in its own binary with the counting allocator, zero allocations while stepping.
add_executable(test_control test_zoh_plant.cpp test_pi_controller.cpp test_relay_elements.cpp)
target_link_libraries(test_control PRIVATE relayrig_control GTest::gtest_main)
gtest_discover_tests(test_control)

add_executable(test_control_allocations test_control_allocations.cpp)
target_link_libraries(test_control_allocations PRIVATE relayrig_control relayrig_alloc_counter GTest::gtest_main)
gtest_discover_tests(test_control_allocations)
