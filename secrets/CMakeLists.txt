# secrets: reading a file that holds a secret (the bus key, the dashboard's
# token hashes), checked on its open descriptor. No dependencies but the C library.
add_library(relayrig_secrets STATIC private_file.cpp)
target_include_directories(relayrig_secrets PUBLIC ${CMAKE_SOURCE_DIR})
