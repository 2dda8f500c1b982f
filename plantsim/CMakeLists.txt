# plantsim: the drive-hardware simulator library (models, steppers, presets,
# the run executive) and the thin `plantsim` executable in build/bin.
add_library(relayrig_plantsim STATIC
  params.cpp drive_model.cpp plant.cpp sensors.cpp first_order.cpp presets.cpp
  faults.cpp executive.cpp offline_runs.cpp cli.cpp run.cpp)
target_include_directories(relayrig_plantsim PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_plantsim PUBLIC relayrig_control relayrig_bus relayrig_realtime relayrig_lcmtypes
                      relayrig_cli Eigen3::Eigen nlohmann_json::nlohmann_json)
# Fallback location of the presets when the executable runs outside a build tree.
target_compile_definitions(relayrig_plantsim PRIVATE
  RELAYRIG_PLANTSIM_SOURCE_PRESET_DIR="${CMAKE_CURRENT_SOURCE_DIR}/presets")

# The presets travel with the executable: build/share/relayrig/presets, found
# relative to /proc/self/exe (plantsim/presets.cpp), so any cwd works.
file(GLOB RELAYRIG_PLANTSIM_PRESETS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/presets/*.json)
set(preset_outputs)
foreach(p IN LISTS RELAYRIG_PLANTSIM_PRESETS)
  get_filename_component(n ${p} NAME)
  set(o ${CMAKE_BINARY_DIR}/share/relayrig/presets/${n})
  add_custom_command(OUTPUT ${o} COMMAND ${CMAKE_COMMAND} -E copy_if_different ${p} ${o} DEPENDS ${p}
                     COMMENT "preset ${n}" VERBATIM)
  list(APPEND preset_outputs ${o})
endforeach()
add_custom_target(relayrig_plantsim_presets ALL DEPENDS ${preset_outputs})
add_dependencies(relayrig_plantsim relayrig_plantsim_presets)

add_executable(plantsim cli/main.cpp)
target_link_libraries(plantsim PRIVATE relayrig_plantsim)

if(RELAYRIG_BUILD_BENCHMARKS)
  add_executable(bench_plantsim bench/bench_plantsim.cpp)
  target_link_libraries(bench_plantsim PRIVATE relayrig_plantsim benchmark::benchmark)
endif()
