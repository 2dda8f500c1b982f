# dashboard: the dashboard's back end (REST over the run store, bus events,
# status and scope relayed to /ws, campaigns started from the browser). The
# generic HTTP/WebSocket server is web/; Beast stays behind web/server.hpp.
# frames.* is the one producer of the JSON the dashboard reads (docs/web.md); it
# needs only the message types, so the browser test's fixture server uses it too.
add_library(relayrig_dashboard_frames STATIC frames.cpp)
target_include_directories(relayrig_dashboard_frames PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_dashboard_frames PUBLIC relayrig_lcmtypes nlohmann_json::nlohmann_json)

add_library(relayrig_dashboard STATIC backend.cpp)
target_include_directories(relayrig_dashboard PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_dashboard PUBLIC relayrig_dashboard_frames relayrig_rig relayrig_store relayrig_bus
                      PRIVATE relayrig_web spdlog::spdlog)

# What the dashboard and rig export-gains show of a run's designs: the fitted
# model, the recommended design, one design's curves (design_view), the
# firmware form (gains_export), the stabilising set (region_view). Over the rig's stored runs and the tuner.
add_library(relayrig_dashboard_views STATIC design_view.cpp gains_export.cpp history_view.cpp region_view.cpp)
target_include_directories(relayrig_dashboard_views PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_dashboard_views PUBLIC relayrig_dashboard_frames relayrig_rig relayrig_store relayrig_control
                      relayrig_web fmt::fmt)
target_link_libraries(relayrig_dashboard PUBLIC relayrig_dashboard_views)
