add_executable(test_common test_runtime.cpp test_cli.cpp test_latency_histogram.cpp test_auth.cpp test_log_reader.cpp
               test_run_loop.cpp)
target_link_libraries(test_common PRIVATE reflex_service reflex_catch_main)
catch_discover_tests(test_common)

# The kernel-side channel filter on a real udpm socket (inside tools/netns-run).
get_filename_component(_repo "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
add_executable(test_channel_filter test_channel_filter.cpp)
target_link_libraries(test_channel_filter PRIVATE reflex_service reflex_catch_main)
set_target_properties(test_channel_filter PROPERTIES CROSSCOMPILING_EMULATOR ${_repo}/tools/netns-run)
catch_discover_tests(test_channel_filter)

# LCM udpm floor on this machine (benchmark, run inside tools/netns-run; `make bench` does).
add_executable(bench-transport bench_transport.cpp)
target_link_libraries(bench-transport PRIVATE lcm reflex_cli)
target_include_directories(bench-transport PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)

# Sign + verify cost per message (benchmark; `make bench`).
add_executable(bench-auth bench_auth.cpp)
target_link_libraries(bench-auth PRIVATE reflex_service)
