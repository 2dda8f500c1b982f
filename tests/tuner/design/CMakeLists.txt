# Seed 2 (Lambert W pole placement, Smith predictor) half of the tuner and the
# closed-loop evaluation: library tests, CLI contract tests against the built
# tuner binary, and the benchmark.
add_executable(test_tuner_design
  lambert_w_test.cpp
  delay_roots_test.cpp
  pole_placement_test.cpp
  closed_loop_test.cpp
  stability_region_test.cpp
  seed2_reproduction_test.cpp
  smith_loop_test.cpp
  design_cli_test.cpp)
target_link_libraries(test_tuner_design PRIVATE relayrig_tuner GTest::gtest_main nlohmann_json::nlohmann_json)
# The CLI tests run the real executable (exit codes 2 and 3 of the contract).
target_compile_definitions(test_tuner_design PRIVATE TUNER_BIN="$<TARGET_FILE:tuner>")
add_dependencies(test_tuner_design tuner)
gtest_discover_tests(test_tuner_design DISCOVERY_TIMEOUT 60)

if(RELAYRIG_BUILD_BENCHMARKS)
  add_executable(bench_tuner_design bench_design.cpp)
  target_link_libraries(bench_tuner_design PRIVATE relayrig_tuner benchmark::benchmark_main)
endif()
