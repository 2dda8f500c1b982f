# Tests mirror the source folders. Each folder's tests register themselves with
# CTest through gtest_discover_tests.
# Test programs are kept out of build/bin (which holds the user-facing executables).
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_subdirectory(support)
# Folders to build tests for (all by default; a subset speeds up work on one part).
# -DRELAYRIG_TEST_FOLDERS="bus;rig" builds only those.
if(NOT DEFINED RELAYRIG_TEST_FOLDERS)
  set(RELAYRIG_TEST_FOLDERS "cli;bus;control;firmware;link;tuner;plantsim;store;rig;accept;dashboard;web")
endif()
foreach(dir IN LISTS RELAYRIG_TEST_FOLDERS)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
