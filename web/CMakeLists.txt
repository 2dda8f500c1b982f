# web: the HTTP/WebSocket server library (relayrig_web) and the dashboard.
#
# Boost.Beast is included by server.cpp alone (one translation unit costs ~40 s
# and ~0.9 GB to compile here); everything else sees web/server.hpp, which does
# not include it.
# TLS, token hashes and random tokens come from OpenSSL (libssl-dev).
find_package(OpenSSL 3 REQUIRED)
add_library(relayrig_web STATIC server.cpp dispatch.cpp request_target.cpp static_files.cpp auth.cpp tokens.cpp)
target_include_directories(relayrig_web PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(relayrig_web
  PUBLIC Threads::Threads
  PRIVATE Boost::headers nlohmann_json::nlohmann_json relayrig_secrets OpenSSL::SSL OpenSSL::Crypto)

# The dashboard is staged into the build tree: web/static plus the npm packages'
# dist files (web/node_modules, installed by `npm ci` from web/package-lock.json)
# under vendor/. default_static_dir() returns this folder.
set(RELAYRIG_WEB_STATIC_STAGE ${CMAKE_BINARY_DIR}/web/static CACHE INTERNAL "staged dashboard files")
set(RELAYRIG_WEB_VENDOR_FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/node_modules/uplot/dist/uPlot.iife.min.js
  ${CMAKE_CURRENT_SOURCE_DIR}/node_modules/uplot/dist/uPlot.min.css)
# Runs on every build (a few small files; unchanged ones are skipped), so that
# an `npm ci` after the first build is picked up without reconfiguring.
add_custom_target(relayrig_web_static ALL
  COMMAND ${CMAKE_COMMAND} -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/static -DDEST=${RELAYRIG_WEB_STATIC_STAGE}
          "-DVENDOR=${RELAYRIG_WEB_VENDOR_FILES}" -P ${CMAKE_CURRENT_SOURCE_DIR}/stage_static.cmake
  COMMENT "Staging the dashboard into ${RELAYRIG_WEB_STATIC_STAGE}"
  VERBATIM)
add_dependencies(relayrig_web relayrig_web_static)
set_source_files_properties(static_files.cpp PROPERTIES
  COMPILE_DEFINITIONS "RELAYRIG_WEB_STAGED_STATIC_DIR=\"${RELAYRIG_WEB_STATIC_STAGE}\"")
