add_executable(test_config test_robot_yaml.cpp)
target_link_libraries(test_config PRIVATE reflex_config reflex_catch_main)
target_compile_definitions(test_config PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
catch_discover_tests(test_config)
