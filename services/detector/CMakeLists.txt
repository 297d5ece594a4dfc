# reflex-detector: thin process around reflex::core::Detector (direct method, MO bank, thresholds,
# isolation, classification). The node library is what the service tests drive over memq://.
reflex_add_service(reflex-detector reflex_detector_node SOURCES detector_node.cpp detector_yaml.cpp
                   LINK reflex_core reflex_config reflex_service reflex_lcmtypes OPTIONS -O2)

# Benchmark (not a test): per-sample detector step, median us.
add_executable(bench-detector bench_detector.cpp)
target_link_libraries(bench-detector PRIVATE reflex_core)
target_compile_options(bench-detector PRIVATE -O2)
