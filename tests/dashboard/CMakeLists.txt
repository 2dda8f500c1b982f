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
