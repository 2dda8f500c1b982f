# Tests mirror the source folders. Each folder's tests register themselves with
# CTest through gtest_discover_tests.
# Test programs are kept out of build/bin (which holds the user-facing executables).
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_subdirectory(support)
foreach(dir bus firmware tuner plantsim rig web)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
