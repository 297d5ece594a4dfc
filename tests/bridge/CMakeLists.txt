# Bridge tests. In-process (no LCM): model consistency, loop closure, IMU vs eqs. 8-9, qacc and
# the IMU window vs the sampled pose, sensor statistics, trajectory checks. Over udpm inside
# tools/netns-run (the bridge as a child process, the test as its echo peer): scenarios,
# determinism, watchdog, bad input.
get_filename_component(_repo "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
# lcm-gen's C++ decoders write doubles through int64 pointers; with strict aliasing GCC may keep
# a value-initialised message's doubles at 0 after decode() (seen here). Compile LCM users without.
add_compile_options(-fno-strict-aliasing)
add_executable(test_bridge_sim test_bridge_sim.cpp test_sim_motion.cpp test_bench_profile.cpp)
target_link_libraries(test_bridge_sim PRIVATE reflex_bridge reflex_catch_main)
target_compile_definitions(test_bridge_sim PRIVATE REFLEX_SOURCE_DIR="${_repo}")
catch_discover_tests(test_bridge_sim)

add_executable(test_bridge_lcm test_bridge_lcm.cpp)
target_link_libraries(test_bridge_lcm PRIVATE reflex_lcmtypes reflex_core reflex_service reflex_catch_main)
target_compile_definitions(test_bridge_lcm PRIVATE REFLEX_SOURCE_DIR="${_repo}"
                           REFLEX_BRIDGE_EXE="$<TARGET_FILE:reflex-bridge>")
add_dependencies(test_bridge_lcm reflex-bridge)
set_target_properties(test_bridge_lcm PROPERTIES
                      CROSSCOMPILING_EMULATOR ${_repo}/tools/netns-run)
catch_discover_tests(test_bridge_lcm)

add_executable(bench-bridge bench_bridge.cpp)
target_link_libraries(bench-bridge PRIVATE reflex_bridge)
target_include_directories(bench-bridge PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
target_compile_definitions(bench-bridge PRIVATE REFLEX_SOURCE_DIR="${_repo}"
                           REFLEX_BRIDGE_EXE="$<TARGET_FILE:reflex-bridge>")
add_dependencies(bench-bridge reflex-bridge)
