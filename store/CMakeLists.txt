# store: every tuning run in a SQLite file (requests, points, designs,
# validations, raw records).
add_library(relayrig_store STATIC run_store.cpp)
target_include_directories(relayrig_store PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_store PUBLIC nlohmann_json::nlohmann_json SQLite::SQLite3)
