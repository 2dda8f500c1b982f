# relayrig_add_lcm_c_types(<target> PACKAGE <pkg> SOURCE_DIR <dir> TYPES <file.lcm>...)
# Generates C code (`lcm-gen -c --c-no-pubsub`) from .lcm files at build time (never committed) into
# ${CMAKE_CURRENT_BINARY_DIR}/gen_c and compiles it into a static library, for firmware that does not
# link liblcm: the generated code needs only lcm/lcm_coretypes.h, a header-only part of liblcm-dev
# that includes nothing but <stdio.h>, <stdint.h>, <string.h> and <stdlib.h>. The caller enables C.
function(relayrig_add_lcm_c_types target)
  cmake_parse_arguments(ARG "" "PACKAGE;SOURCE_DIR" "TYPES" ${ARGN})
  set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen_c)
  set(sources)
  set(headers)
  foreach(lcm_file IN LISTS ARG_TYPES)
    get_filename_component(type_name ${lcm_file} NAME_WE)
    set(stem ${gen_dir}/${ARG_PACKAGE}_${type_name})
    add_custom_command(
      OUTPUT ${stem}.c ${stem}.h
      COMMAND ${CMAKE_COMMAND} -E make_directory ${gen_dir}
      COMMAND ${LCM_GEN_EXECUTABLE} --c --c-no-pubsub --c-cpath ${gen_dir} --c-hpath ${gen_dir}
              ${ARG_SOURCE_DIR}/${lcm_file}
      DEPENDS ${ARG_SOURCE_DIR}/${lcm_file} ${LCM_GEN_EXECUTABLE}
      COMMENT "lcm-gen -c ${lcm_file}"
      VERBATIM)
    list(APPEND sources ${stem}.c)
    list(APPEND headers ${stem}.h)
  endforeach()
  add_library(${target} STATIC ${sources} ${headers})
  set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  # lcm-gen's code compares a function pointer with void* (-Wpedantic) and leaves a parameter unused.
  target_compile_options(${target} PRIVATE -Wno-pedantic -Wno-unused-parameter)
  target_include_directories(${target} SYSTEM PUBLIC ${gen_dir} ${LCM_INCLUDE_DIR})
endfunction()
