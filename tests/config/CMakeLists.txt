add_executable(test_config test_robot_yaml.cpp test_yaml_reader.cpp)
target_link_libraries(test_config PRIVATE reflex_config reflex_catch_main)
target_compile_definitions(test_config PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
catch_discover_tests(test_config)

# The services themselves: a bad config stops start-up with exit 2 and a message naming it.
add_executable(test_config_services test_config_services.cpp)
target_link_libraries(test_config_services PRIVATE reflex_catch_main)
target_compile_definitions(test_config_services PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  REFLEX_BIN_DIR="$<TARGET_FILE_DIR:reflex-safety>")
add_dependencies(test_config_services reflex-bridge reflex-estimator reflex-detector reflex-safety)
catch_discover_tests(test_config_services)
