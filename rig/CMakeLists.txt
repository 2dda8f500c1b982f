# rig: the orchestrator (campaigns, acceptance suites, the demo) and the
# emulated controller's bus service; `rig` is a thin main over them.
add_library(relayrig_rig STATIC ctrl_service.cpp commands.cpp campaign.cpp store.cpp step_metrics.cpp
                               child_process.cpp demo.cpp dashboard.cpp)
target_include_directories(relayrig_rig PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_rig PUBLIC relayrig_bus relayrig_firmware relayrig_tuner CLI11::CLI11
                                          nlohmann_json::nlohmann_json SQLite::SQLite3
                                   PRIVATE relayrig_web)

add_executable(rig main.cpp)
target_link_libraries(rig PRIVATE relayrig_rig)
