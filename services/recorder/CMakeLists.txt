# reflex-record: the run's recorder (every udpm datagram into an LCM log; docs/design.md, "Recording").
# No LCM library: it reads the group's socket itself.
add_library(reflex_record STATIC record.cpp)
target_include_directories(reflex_record PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(reflex_record PRIVATE -O2)

add_executable(reflex-record main.cpp)
target_link_libraries(reflex-record PRIVATE reflex_record reflex_cli)
target_compile_options(reflex-record PRIVATE -O2)
