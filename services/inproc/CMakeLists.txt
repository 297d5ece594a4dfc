# reflex-inproc: the four services' node classes in one process on LCM memq:// (lockstep), recording
# into an LCM log (docs/design.md, transport "inproc"). Needs the simulator (REFLEX_BUILD_SIM).
add_library(reflex_inproc STATIC inproc.cpp)
target_include_directories(reflex_inproc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_inproc PUBLIC reflex_bridge reflex_estimator_svc reflex_detector_node
                      reflex_safety_node reflex_record)
# -fno-strict-aliasing: lcm-gen's decoders type-pun doubles through int64 (see tests/bridge).
target_compile_options(reflex_inproc PRIVATE -O2 -fno-strict-aliasing)

add_executable(reflex-inproc main.cpp)
target_compile_options(reflex-inproc PRIVATE -fno-strict-aliasing)
target_link_libraries(reflex-inproc PRIVATE reflex_inproc)
get_filename_component(_repo "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
target_compile_definitions(reflex-inproc PRIVATE REFLEX_SOURCE_DIR="${_repo}")

# Benchmark (not a test): real-time factor of whole inproc runs per shipped scenario, and the
# per-sample cost per channel.
add_executable(bench-inproc bench_inproc.cpp)
target_compile_options(bench-inproc PRIVATE -fno-strict-aliasing)
target_link_libraries(bench-inproc PRIVATE reflex_inproc)
target_compile_definitions(bench-inproc PRIVATE REFLEX_SOURCE_DIR="${_repo}")
