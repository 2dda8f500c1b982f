# OpenSSL (libssl-dev): the bus key's HMAC-SHA256 (auth.cpp).
find_package(OpenSSL 3 REQUIRED)
# bus: the contract beyond the .lcm types (channels, faults, version, injected
# faults and their JSON form), fixed-buffer codec, the LCM owner, the real-time channels' own UDP
# transport (LCM's datagram format, framed by firmware/link) and the lockstep exchange.
add_library(relayrig_bus STATIC auth.cpp contract.cpp dispatch.cpp lcm_bus.cpp udp_bus.cpp heartbeat.cpp scenario_faults.cpp
                                scenario_json.cpp json_fields.cpp)
target_include_directories(relayrig_bus PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_bus PUBLIC relayrig_lcmtypes relayrig_realtime lcm::lcm nlohmann_json::nlohmann_json
                      relayrig_fwlink PRIVATE relayrig_fwlink_posix relayrig_secrets OpenSSL::Crypto)
