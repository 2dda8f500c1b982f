# rig accept: the suite parser against docs/accept.md's schema and the shipped
# suites, the judge, JUnit, shards and history (unit); and rig accept / rig history
# as processes over the real bus with plantsim and rig ctrl (./rig.sh test runs it
# in a private network namespace).
add_executable(test_accept test_suite.cpp test_reports.cpp)
target_link_libraries(test_accept PRIVATE relayrig_rig GTest::gtest_main)
target_compile_definitions(test_accept PRIVATE RELAYRIG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(test_accept)

add_executable(test_accept_over_bus test_accept_over_bus.cpp)
target_link_libraries(test_accept_over_bus PRIVATE relayrig_rig GTest::gtest_main)
target_include_directories(test_accept_over_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_accept_over_bus PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>"
                                                        RELAYRIG_RIG="$<TARGET_FILE:rig>"
                                                        RELAYRIG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(test_accept_over_bus plantsim rig)
gtest_discover_tests(test_accept_over_bus PROPERTIES TIMEOUT 120)

# A shipped suite as the README's CI recipe runs it: rig accept --spawn-local, its
# own bus port (other tests run beside it under -j2), JUnit into the build tree.
add_test(NAME accept_shipped_suite
         COMMAND rig accept ${CMAKE_SOURCE_DIR}/rig/suites/ema-current-loops.json --spawn-local
                 --lcm-url "udpm://239.255.76.67:7711?ttl=0&recv_buf_size=2097152"
                 --junit ${CMAKE_BINARY_DIR}/tests/accept_shipped_suite.xml)
set_tests_properties(accept_shipped_suite PROPERTIES TIMEOUT 120)

# A durable store (issue 10, item 6): rig accept --spawn-local SIGKILLed after its n-th committed
# result (--kill-after-results n), SQLite's integrity_check, and --resume to the uninterrupted table.
add_executable(test_accept_resume_over_bus test_accept_resume_over_bus.cpp)
target_link_libraries(test_accept_resume_over_bus PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_include_directories(test_accept_resume_over_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_accept_resume_over_bus PRIVATE RELAYRIG_RIG="$<TARGET_FILE:rig>"
                                                               RELAYRIG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(test_accept_resume_over_bus plantsim rig)
# Serial: seven local lockstep rigs one after the other, each taking both cores of a 2-core machine.
gtest_discover_tests(test_accept_resume_over_bus PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
