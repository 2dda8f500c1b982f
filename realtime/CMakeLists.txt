# realtime: what the real-time threads of plantsim and the controller service
# share: the wait-free queues to and from their housekeeping threads, the
# clocks, and the set-up of a real-time thread (timer slack, SCHED_FIFO,
# mlockall, CPU affinity). No dependencies but the C library.
add_library(relayrig_realtime STATIC thread_setup.cpp)
target_include_directories(relayrig_realtime PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_realtime PUBLIC Threads::Threads)
