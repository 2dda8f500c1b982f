# firmware: the emulated DSP firmware of the controller under test (rig ctrl).
add_library(relayrig_firmware STATIC controller.cpp)
target_include_directories(relayrig_firmware PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_firmware PUBLIC relayrig_control relayrig_lcmtypes)
