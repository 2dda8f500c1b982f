# cmake -DSOURCE=web/static -DDEST=<build>/web/static -DVENDOR="a;b" -P stage_static.cmake
# Copies the dashboard and the vendored npm dist files into the build tree. A
# missing npm file (no `npm ci` yet) is a warning, not an error: the server then
# runs and the dashboard says which file is missing.
# file(COPY) keeps timestamps and skips files already there with the same one.
file(MAKE_DIRECTORY ${DEST}/vendor)
file(COPY ${SOURCE}/ DESTINATION ${DEST})
foreach(f IN LISTS VENDOR)
  if(EXISTS ${f})
    file(COPY ${f} DESTINATION ${DEST}/vendor)
  else()
    message(WARNING "dashboard: ${f} is missing; run `npm ci` in web/ (./rig.sh setup does)")
  endif()
endforeach()
