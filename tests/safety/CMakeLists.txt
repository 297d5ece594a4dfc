# The safety service: its node over memq://, authenticated resets and wrenches (the state
# machine is tested in tests/core).
add_executable(test_safety test_safety_node.cpp test_safety_auth.cpp)
target_link_libraries(test_safety PRIVATE reflex_safety_node reflex_catch_main)
target_compile_definitions(test_safety PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
catch_discover_tests(test_safety)
