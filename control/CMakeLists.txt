# control: the discrete control elements shared by the firmware, the tuner and
# plantsim (docs/control.md). Dependency-free: the C++ standard library only, no
# Eigen, no LCM, no I/O. Every element's step() is real-time safe.
add_library(relayrig_control STATIC zoh_plant.cpp smith_predictor.cpp)
target_include_directories(relayrig_control PUBLIC ${CMAKE_SOURCE_DIR})
