# firmware: the emulated DSP firmware of the controller under test. The core
# (relayrig_firmware) knows only the message types; the bus service that runs it
# on LCM (`rig ctrl`) is relayrig_firmware_service, so that the orchestrator
# depends on the contract, never on the firmware it tests.
add_library(relayrig_firmware STATIC controller.cpp command_gate.cpp firmware_id.cpp)
# The default firmware id (firmware/firmware_id.hpp): the project's version and the commit configured.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE RELAYRIG_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT RELAYRIG_GIT_COMMIT)
  set(RELAYRIG_GIT_COMMIT unknown)
endif()
set_source_files_properties(firmware_id.cpp PROPERTIES COMPILE_DEFINITIONS
                            RELAYRIG_BUILD_ID="${PROJECT_VERSION}+${RELAYRIG_GIT_COMMIT}")
target_include_directories(relayrig_firmware PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_firmware PUBLIC relayrig_control relayrig_lcmtypes)

add_library(relayrig_firmware_service STATIC service.cpp)
target_link_libraries(relayrig_firmware_service PUBLIC relayrig_firmware relayrig_bus relayrig_realtime spdlog::spdlog)
