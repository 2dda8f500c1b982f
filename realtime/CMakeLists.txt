# realtime: what the real-time threads of plantsim and the controller service
# share (the wait-free queues to and from their housekeeping threads). Header
# only, no dependencies.
add_library(relayrig_realtime INTERFACE)
target_include_directories(relayrig_realtime INTERFACE ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_realtime INTERFACE Threads::Threads)
