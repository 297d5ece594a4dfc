# reflex-safety: thin process around reflex::core::SafetyMachine (latched reactions, fail-safe).
add_library(reflex_safety_node STATIC safety_node.cpp safety_yaml.cpp)
target_include_directories(reflex_safety_node PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_safety_node PUBLIC reflex_core reflex_config reflex_service reflex_lcmtypes)
target_compile_options(reflex_safety_node PRIVATE -O2)

add_executable(reflex-safety main.cpp)
target_link_libraries(reflex-safety PRIVATE reflex_safety_node)
target_compile_definitions(reflex-safety PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# Benchmark (not a test): one safety step (wrench in, command out), median us. Goal <= 1 us.
add_executable(bench-safety bench_safety.cpp)
target_link_libraries(bench-safety PRIVATE reflex_core)
target_compile_options(bench-safety PRIVATE -O2)
