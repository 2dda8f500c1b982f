# The shared command-line entry (cli/): exit codes, the error line, --log-level.
add_executable(test_cli entry_test.cpp)
target_link_libraries(test_cli PRIVATE relayrig_cli GTest::gtest_main)
gtest_discover_tests(test_cli TEST_PREFIX "cli." DISCOVERY_TIMEOUT 60)
