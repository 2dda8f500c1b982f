# cli: the one entry of the three executables (parse, run, exit codes, the
# "error: <flag>: ..." line, --log-level and the stderr logger) and the
# validators that word bad values the same way.
add_library(relayrig_cli STATIC entry.cpp validators.cpp)
target_include_directories(relayrig_cli PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_cli PUBLIC CLI11::CLI11 spdlog::spdlog fmt::fmt)
