# The speed loop's true model (tuner/speed_loop_model.hpp) against plantsim's
# plant core and the emulated firmware in one process: a sine test at the
# speed-loop rate, so that "truth" is checked against the simulation it models.
add_executable(test_tuner_speed speed_loop_model_test.cpp)
target_link_libraries(test_tuner_speed PRIVATE relayrig_tuner relayrig_plantsim relayrig_firmware GTest::gtest_main)
target_include_directories(test_tuner_speed PRIVATE ${CMAKE_SOURCE_DIR}/tests)
gtest_discover_tests(test_tuner_speed TEST_PREFIX "tuner.speed." DISCOVERY_TIMEOUT 60)
