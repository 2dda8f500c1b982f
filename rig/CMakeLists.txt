# rig: the orchestrator (campaigns over the bus, validation step metrics, the
# rig's child processes) and the thin `rig` executable (rig/cli/) over it, the
# dashboard back end and the controller service.
add_library(relayrig_rig STATIC campaign.cpp cascade.cpp preparation.cpp campaign_json.cpp relay_point.cpp recording.cpp log_analysis.cpp rig_link.cpp experiment_checks.cpp step_metrics.cpp
                              child_process.cpp local_rig.cpp in_process_rig.cpp stored_run.cpp accept/suite.cpp accept/runner.cpp
                              accept/junit.cpp
                              accept/history.cpp)
target_include_directories(relayrig_rig PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_rig PUBLIC relayrig_bus relayrig_tuner relayrig_store relayrig_plantsim relayrig_firmware nlohmann_json::nlohmann_json fmt::fmt)

add_executable(rig cli/main.cpp cli/ctrl_command.cpp cli/tune_command.cpp cli/dashboard_commands.cpp cli/runs_command.cpp cli/show_command.cpp
                   cli/bridge_command.cpp cli/token_command.cpp cli/accept_command.cpp
                   cli/analyze_command.cpp)
target_link_libraries(rig PRIVATE relayrig_rig relayrig_dashboard relayrig_web relayrig_firmware_service
                                  relayrig_fwlink_host relayrig_cli)
