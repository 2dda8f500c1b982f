# firmware: the emulated DSP firmware of the controller under test. The core
# (relayrig_firmware) knows only the message types; the bus service that runs it
# on LCM (`rig ctrl`) is relayrig_firmware_service, so that the orchestrator
# depends on the contract, never on the firmware it tests.
add_library(relayrig_firmware STATIC controller.cpp command_gate.cpp)
target_include_directories(relayrig_firmware PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_firmware PUBLIC relayrig_control relayrig_lcmtypes)

add_library(relayrig_firmware_service STATIC service.cpp)
target_link_libraries(relayrig_firmware_service PUBLIC relayrig_firmware relayrig_bus relayrig_realtime spdlog::spdlog)
