# relayrig_add_lcm_types(<target> PACKAGE <pkg> TYPES <file.lcm>...)
# Generates C++ headers from .lcm files at build time (never committed) into
# ${CMAKE_CURRENT_BINARY_DIR}/gen and exposes them through an INTERFACE target.
function(relayrig_add_lcm_types target)
  cmake_parse_arguments(ARG "" "PACKAGE" "TYPES" ${ARGN})
  set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
  set(headers)
  foreach(lcm_file IN LISTS ARG_TYPES)
    get_filename_component(type_name ${lcm_file} NAME_WE)
    set(header ${gen_dir}/${ARG_PACKAGE}/${type_name}.hpp)
    add_custom_command(
      OUTPUT ${header}
      COMMAND ${LCM_GEN_EXECUTABLE} --cpp --cpp-hpath ${gen_dir} ${CMAKE_CURRENT_SOURCE_DIR}/${lcm_file}
      DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${lcm_file} ${LCM_GEN_EXECUTABLE}
      COMMENT "lcm-gen ${lcm_file}"
      VERBATIM)
    list(APPEND headers ${header})
  endforeach()
  add_custom_target(${target}_generate DEPENDS ${headers})
  add_library(${target} INTERFACE)
  add_dependencies(${target} ${target}_generate)
  # SYSTEM: lcm-gen's code trips -Wpedantic (void* vs function pointer in nested hashes).
  target_include_directories(${target} SYSTEM INTERFACE ${gen_dir})
  target_link_libraries(${target} INTERFACE lcm::lcm)
endfunction()
