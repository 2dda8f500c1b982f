add_executable(test_firmware test_firmware.cpp test_smith_predictor.cpp)
target_link_libraries(test_firmware PRIVATE relayrig_firmware GTest::gtest_main)
gtest_discover_tests(test_firmware)

add_executable(test_firmware_allocations test_firmware_allocations.cpp)
target_link_libraries(test_firmware_allocations PRIVATE relayrig_firmware relayrig_alloc_counter GTest::gtest_main)
target_include_directories(test_firmware_allocations PRIVATE ${CMAKE_SOURCE_DIR}/tests)
gtest_discover_tests(test_firmware_allocations)

# The controller service's loop body over udpm (in the private network namespace of ./rig.sh test).
add_executable(test_service_allocations test_service_allocations.cpp)
target_link_libraries(test_service_allocations PRIVATE relayrig_firmware_service relayrig_alloc_counter
                      GTest::gtest_main)
target_include_directories(test_service_allocations PRIVATE ${CMAKE_SOURCE_DIR}/tests)
gtest_discover_tests(test_service_allocations)

# The real-time thread's set-up and the housekeeping thread's (SCHED_FIFO where permitted).
add_executable(test_service_threads test_service_threads.cpp)
target_link_libraries(test_service_threads PRIVATE relayrig_firmware_service GTest::gtest_main)
gtest_discover_tests(test_service_threads)
