# reflex-safety: thin process around reflex::core::SafetyMachine (latched reactions, fail-safe).
reflex_add_service(reflex-safety reflex_safety_node SOURCES safety_node.cpp safety_yaml.cpp
                   LINK reflex_core reflex_config reflex_service reflex_lcmtypes OPTIONS -O2)

# Benchmark (not a test): one safety step (wrench in, command out), median us. Goal <= 1 us.
add_executable(bench-safety bench_safety.cpp)
target_link_libraries(bench-safety PRIVATE reflex_core reflex_cli)
target_compile_options(bench-safety PRIVATE -O2)
