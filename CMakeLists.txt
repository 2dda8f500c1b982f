cmake_minimum_required(VERSION 3.25)
project(RelayRig VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# Executables land in build/bin so that the README's paths hold for every build.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(RELAYRIG_WERROR "Treat warnings as errors" OFF)
option(RELAYRIG_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(RELAYRIG_BUILD_TESTS "Build the test suite" ON)
option(RELAYRIG_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)

add_compile_options(-Wall -Wextra -Wpedantic)
if(RELAYRIG_WERROR)
  add_compile_options(-Werror)
endif()
if(RELAYRIG_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(RelayRigDependencies)
include(RelayRigLcm)

add_subdirectory(lcmtypes)
add_subdirectory(bus)
add_subdirectory(firmware)
add_subdirectory(tuner)
add_subdirectory(plantsim)
add_subdirectory(rig)
add_subdirectory(web)

if(RELAYRIG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
