add_executable(test_rig test_step_metrics_and_request.cpp test_experiment_checks.cpp test_cascade_request.cpp
                        test_in_process_rig.cpp)
target_link_libraries(test_rig PRIVATE relayrig_rig GTest::gtest_main)
gtest_discover_tests(test_rig)

# Crosses processes over the real UDP multicast provider (./rig.sh test runs it
# in a private network namespace).
add_executable(test_rig_over_bus test_campaign_over_bus.cpp test_record_gaps.cpp test_speed_campaign_over_bus.cpp)
target_link_libraries(test_rig_over_bus PRIVATE relayrig_rig GTest::gtest_main)
target_include_directories(test_rig_over_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_rig_over_bus PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>"
                                                     RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(test_rig_over_bus plantsim rig)
gtest_discover_tests(test_rig_over_bus PROPERTIES TIMEOUT 120)

# Bus authentication between the rig's processes (--bus-key; docs/security.md).
add_executable(test_bus_auth_over_bus test_bus_auth_over_bus.cpp)
target_link_libraries(test_bus_auth_over_bus PRIVATE relayrig_bus GTest::gtest_main nlohmann_json::nlohmann_json)
target_include_directories(test_bus_auth_over_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_bus_auth_over_bus PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>"
                                                          RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(test_bus_auth_over_bus plantsim rig)
gtest_discover_tests(test_bus_auth_over_bus PROPERTIES TIMEOUT 300)

add_executable(test_plant_lockstep test_plant_lockstep.cpp)
target_link_libraries(test_plant_lockstep PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_include_directories(test_plant_lockstep PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_plant_lockstep PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>"
                                                       RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(test_plant_lockstep plantsim rig)
gtest_discover_tests(test_plant_lockstep PROPERTIES TIMEOUT 180)

# Malformed datagrams of every type on every channel of a running rig (docs/bad-inputs.md).
add_executable(test_crafted_datagrams test_crafted_datagrams.cpp)
target_link_libraries(test_crafted_datagrams PRIVATE relayrig_bus GTest::gtest_main nlohmann_json::nlohmann_json)
target_include_directories(test_crafted_datagrams PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_crafted_datagrams PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>"
                                                          RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(test_crafted_datagrams plantsim rig)
gtest_discover_tests(test_crafted_datagrams PROPERTIES TIMEOUT 120)

# Fail safe (issue 9): SIGINT/SIGKILL of rig tune, trips, a killed or stopped
# controller, refusals and interrupted runs, across real processes on the bus.
add_executable(test_fail_safe test_fail_safe.cpp)
target_link_libraries(test_fail_safe PRIVATE relayrig_rig GTest::gtest_main)
target_include_directories(test_fail_safe PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_fail_safe PRIVATE RELAYRIG_PLANTSIM="$<TARGET_FILE:plantsim>" RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(test_fail_safe plantsim rig)
# Serial: each case runs its own lockstep rig (and some rig serve or rig tune); two at once on a
# 2-core machine starved bounded waits in fresh-clone CTest orders (an HTTP answer past 5 s).
gtest_discover_tests(test_fail_safe PROPERTIES TIMEOUT 60 RUN_SERIAL TRUE)

# The cascade as a user runs it: rig tune --spawn-local (three processes on the bus).
add_executable(test_cascade_over_bus test_cascade_over_bus.cpp)
target_link_libraries(test_cascade_over_bus PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_include_directories(test_cascade_over_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_cascade_over_bus PRIVATE RELAYRIG_RIG="$<TARGET_FILE:rig>"
                                                          RELAYRIG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(test_cascade_over_bus plantsim rig)
# Serial: each case runs one or two local lockstep rigs, which take both cores of a 2-core machine
# and would starve a neighbouring test of its bounded waits.
gtest_discover_tests(test_cascade_over_bus PROPERTIES TIMEOUT 240 RUN_SERIAL TRUE)

# rig tune --in-process: plant and firmware in rig tune's own process (no bus).
add_executable(test_in_process test_in_process.cpp)
target_link_libraries(test_in_process PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_include_directories(test_in_process PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_in_process PRIVATE RELAYRIG_RIG="$<TARGET_FILE:rig>"
                                                    RELAYRIG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(test_in_process rig)
gtest_discover_tests(test_in_process PROPERTIES TIMEOUT 120)

# docs/cascade-tables.md is what scripts/cascade-tables.sh writes (rig tune --in-process: deterministic).
add_test(NAME cascade_tables_reproduce
         COMMAND /bin/sh -c "OUT=\"$1\" RIG=\"$2\" \"$3/scripts/cascade-tables.sh\" && diff -u \"$3/docs/cascade-tables.md\" \"$1\""
                 sh ${CMAKE_CURRENT_BINARY_DIR}/cascade-tables.md $<TARGET_FILE:rig> ${CMAKE_SOURCE_DIR})
set_tests_properties(cascade_tables_reproduce PROPERTIES TIMEOUT 120)

# Recordings a CI job keeps (issue 10, item 4): rig show and rig export-gains over the store of a
# real cascade (rig tune --spawn-local --store), the C header compiled by the system's cc.
add_executable(test_show_export_over_bus test_show_export_over_bus.cpp)
target_link_libraries(test_show_export_over_bus PRIVATE relayrig_store GTest::gtest_main nlohmann_json::nlohmann_json)
target_include_directories(test_show_export_over_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_show_export_over_bus PRIVATE RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(test_show_export_over_bus plantsim rig)
# Serial, as its neighbours: the cascade's local lockstep rig takes both cores of a 2-core machine.
gtest_discover_tests(test_show_export_over_bus PROPERTIES TIMEOUT 240 RUN_SERIAL TRUE)

# Seed 2's Smith predictor on the rig: rig tune --spawn-local (three processes on the bus) and --in-process.
add_executable(test_smith_over_bus test_smith_over_bus.cpp)
target_link_libraries(test_smith_over_bus PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_include_directories(test_smith_over_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_smith_over_bus PRIVATE RELAYRIG_RIG="$<TARGET_FILE:rig>")
add_dependencies(test_smith_over_bus plantsim rig)
# Serial, as its neighbours: the local lockstep rig takes both cores of a 2-core machine.
gtest_discover_tests(test_smith_over_bus PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
# Recordings a CI job keeps (issue 10, item 4): rig tune and rig accept --record-log over the real
# bus (plantsim and rig ctrl as processes), rig analyze of the log against the live run, liblcm's
# reader and its lcm-logplayer / lcm-logger, damaged logs, the cap and the retention.
add_executable(test_recording_over_bus test_recording_over_bus.cpp)
target_link_libraries(test_recording_over_bus PRIVATE relayrig_lcmtypes lcm::lcm GTest::gtest_main
                                                      nlohmann_json::nlohmann_json)
target_include_directories(test_recording_over_bus PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_recording_over_bus PRIVATE RELAYRIG_RIG="$<TARGET_FILE:rig>"
                                                           RELAYRIG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(test_recording_over_bus plantsim rig)
# Serial, as its neighbours: each case runs a local lockstep rig, which takes both cores of a 2-core machine.
gtest_discover_tests(test_recording_over_bus PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)

# A durable store for campaigns (issue 10, item 6): rig tune killed after its n-th committed point,
# then rig tune --resume, over the bus (--spawn-local) and in-process.
add_executable(test_tune_resume test_tune_resume.cpp)
target_link_libraries(test_tune_resume PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_include_directories(test_tune_resume PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(test_tune_resume PRIVATE RELAYRIG_RIG="$<TARGET_FILE:rig>" RELAYRIG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(test_tune_resume plantsim rig)
# Serial, as its neighbours: each run's local lockstep rig takes both cores of a 2-core machine.
gtest_discover_tests(test_tune_resume PROPERTIES TIMEOUT 240 RUN_SERIAL TRUE)
