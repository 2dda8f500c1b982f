# tuner: pure library (no I/O, no clocks) + the tuner executable.
file(GLOB RELAYRIG_TUNER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(relayrig_tuner STATIC ${RELAYRIG_TUNER_SOURCES})
target_include_directories(relayrig_tuner PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_tuner PUBLIC relayrig_control Eigen3::Eigen)

file(GLOB RELAYRIG_TUNER_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(tuner ${RELAYRIG_TUNER_CLI_SOURCES})
target_link_libraries(tuner PRIVATE relayrig_tuner relayrig_cli nlohmann_json::nlohmann_json)
