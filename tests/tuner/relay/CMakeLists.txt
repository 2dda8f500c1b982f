# Seed 1 (relay auto-tuning) half of the tuner: library tests, CLI contract
# tests against the built tuner binary, and the benchmark.
add_executable(test_tuner_relay
  seed1_reproduction_test.cpp
  estimator_test.cpp
  design_test.cpp
  analysis_test.cpp
  fit_campaign_test.cpp
  campaign_engine_test.cpp
  cli_relay_test.cpp)
target_link_libraries(test_tuner_relay PRIVATE relayrig_tuner GTest::gtest_main)
# The CLI tests run the real executable (exit codes 2 and 3 of the contract).
target_compile_definitions(test_tuner_relay PRIVATE TUNER_BIN="$<TARGET_FILE:tuner>")
add_dependencies(test_tuner_relay tuner)
# CTest names: tuner.relay.<Suite>.<Test>, so `ctest -R tuner.relay` runs this suite.
gtest_discover_tests(test_tuner_relay TEST_PREFIX "tuner.relay." DISCOVERY_TIMEOUT 60)

if(RELAYRIG_BUILD_BENCHMARKS)
  add_executable(bench_tuner_relay bench_relay.cpp)
  target_link_libraries(bench_tuner_relay PRIVATE relayrig_tuner benchmark::benchmark_main)
endif()
