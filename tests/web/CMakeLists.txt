# tests/web: relayrig_web against a plain-socket client (no second Beast
# translation unit), and the dashboard in headless Chromium.
add_executable(test_web test_http.cpp test_websocket.cpp)
target_link_libraries(test_web PRIVATE relayrig_web nlohmann_json::nlohmann_json GTest::gtest_main)
target_include_directories(test_web PRIVATE ${CMAKE_SOURCE_DIR}/tests)
gtest_discover_tests(test_web DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 60)
