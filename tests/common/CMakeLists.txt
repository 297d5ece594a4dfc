add_executable(test_common test_lcmtypes.cpp test_runtime.cpp test_latency_histogram.cpp)
target_link_libraries(test_common PRIVATE reflex_service reflex_catch_main)
catch_discover_tests(test_common)

# LCM udpm floor on this machine (benchmark, run inside tools/netns-run; `make bench` does).
add_executable(bench-transport bench_transport.cpp)
target_link_libraries(bench-transport PRIVATE lcm)
