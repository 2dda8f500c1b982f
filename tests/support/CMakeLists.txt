# Shared test support: the counting allocator (link only into dedicated binaries:
# it replaces the global operator new) and the LCM message fillers.
add_library(relayrig_alloc_counter STATIC alloc_counter.cpp)
target_include_directories(relayrig_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
