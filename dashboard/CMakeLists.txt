# dashboard: the dashboard's back end (REST over the run store, bus events,
# status and scope relayed to /ws, campaigns started from the browser). The
# generic HTTP/WebSocket server is web/; Beast stays behind web/server.hpp.
add_library(relayrig_dashboard STATIC backend.cpp)
target_include_directories(relayrig_dashboard PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_dashboard PUBLIC relayrig_rig relayrig_store relayrig_bus PRIVATE relayrig_web)
