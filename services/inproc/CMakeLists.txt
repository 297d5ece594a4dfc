# reflex-inproc: the four services' node classes in one process on LCM memq:// (lockstep), recording
# into an LCM log (docs/design.md, transport "inproc"). Needs the simulator (REFLEX_BUILD_SIM).
# -fno-strict-aliasing: lcm-gen's decoders type-pun doubles through int64 (see tests/bridge).
reflex_add_service(reflex-inproc reflex_inproc SOURCES inproc.cpp
                   LINK reflex_bridge reflex_estimator_svc reflex_detector_node reflex_safety_node reflex_record
                   OPTIONS -O2 -fno-strict-aliasing MAIN_OPTIONS -fno-strict-aliasing)

# Benchmark (not a test): real-time factor of whole inproc runs per shipped scenario, and the
# per-sample cost per channel.
add_executable(bench-inproc bench_inproc.cpp)
target_compile_options(bench-inproc PRIVATE -fno-strict-aliasing)
target_link_libraries(bench-inproc PRIVATE reflex_inproc)
target_compile_definitions(bench-inproc PRIVATE REFLEX_SOURCE_DIR="${REFLEX_REPO_DIR}")
