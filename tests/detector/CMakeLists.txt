# The detector service: its node over memq:// (the algorithms are tested in tests/core).
add_executable(test_detector test_detector_node.cpp)
target_link_libraries(test_detector PRIVATE reflex_detector_node reflex_catch_main)
target_compile_definitions(test_detector PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
catch_discover_tests(test_detector)
