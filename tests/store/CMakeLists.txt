add_executable(test_store test_run_store.cpp)
target_link_libraries(test_store PRIVATE relayrig_store SQLite::SQLite3 GTest::gtest_main)
gtest_discover_tests(test_store)
