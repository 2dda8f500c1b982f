# firmware/link: the contract for a real DSP (docs/real-dsp.md).
#  relayrig_fwlink_types  the real-time types, commands, acknowledgements and heartbeats as the C code
#                         `lcm-gen -c` generates (needs only lcm/lcm_coretypes.h, never liblcm)
#  relayrig_fwlink        C99, freestanding-friendly: LCM's UDP datagram format, the serial framing
#                         (COBS + CRC-16/CCITT-FALSE), the lockstep controller end, the bridge's
#                         translation. No heap, no OS calls: what a board's firmware links.
#  relayrig_fwlink_posix  this host's devices (C++/POSIX): the UDP multicast socket, serial ports.
#  relayrig_fwlink_host   this host's side of it: the emulated firmware behind the link, the loops of
#                         fw-udp and `rig bridge`.
#  fw-udp                 the emulated firmware as a board would run it: over UDP or a serial line.
enable_language(C)
include(RelayRigLcmC)

relayrig_add_lcm_c_types(relayrig_fwlink_types PACKAGE relayrig SOURCE_DIR ${CMAKE_SOURCE_DIR}/lcmtypes TYPES
  phase_sensors_t.lcm
  phase_actuation_t.lcm
  scalar_sensors_t.lcm
  scalar_actuation_t.lcm
  bus_auth_t.lcm
  ctrl_command_t.lcm
  ctrl_ack_t.lcm
  test_record_t.lcm
  heartbeat_t.lcm)
target_compile_options(relayrig_fwlink_types PRIVATE -ffreestanding)

add_library(relayrig_fwlink STATIC contract.c lcm_udp.c serial_frame.c fw_link.c bridge.c)
set_target_properties(relayrig_fwlink PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
# What a port to a microcontroller compiles with; -Wconversion and -Wshadow catch what a 16-bit int
# or a stricter compiler would.
target_compile_options(relayrig_fwlink PRIVATE -ffreestanding -Wconversion -Wshadow -Wstrict-prototypes
                                               -Wmissing-prototypes)
target_include_directories(relayrig_fwlink PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_fwlink PUBLIC relayrig_fwlink_types)

# The host's devices alone (the UDP multicast socket, serial ports): also the socket of bus/udp_bus,
# the real-time channels' transport of plantsim and rig ctrl.
add_library(relayrig_fwlink_posix STATIC posix_io.cpp)
target_include_directories(relayrig_fwlink_posix PUBLIC ${CMAKE_SOURCE_DIR})

add_library(relayrig_fwlink_host STATIC emulated_board.cpp board_runner.cpp bridge_runner.cpp)
target_link_libraries(relayrig_fwlink_host PUBLIC relayrig_fwlink relayrig_fwlink_posix relayrig_firmware
                                                  relayrig_realtime nlohmann_json::nlohmann_json spdlog::spdlog)

add_executable(fw-udp fw_udp.cpp)
target_link_libraries(fw-udp PRIVATE relayrig_fwlink_host relayrig_cli)
