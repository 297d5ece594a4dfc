# reflex-detector: thin process around reflex::core::Detector (direct method, MO bank, thresholds,
# isolation, classification). The node library is what the service tests drive over memq://.
# The config reader and the offline threshold derivation (threshold_logs.h, the one derivation:
# `reflex-calib thresholds` runs it) are a library of their own: calib links it without the node.
add_library(reflex_detector_config STATIC detector_yaml.cpp threshold_logs.cpp)
target_include_directories(reflex_detector_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_detector_config PUBLIC reflex_core reflex_config reflex_service reflex_lcmtypes)
target_compile_options(reflex_detector_config PUBLIC -fno-strict-aliasing)  # LCM types (calib/CMakeLists.txt)

reflex_add_service(reflex-detector reflex_detector_node SOURCES detector_node.cpp
                   LINK reflex_detector_config reflex_core reflex_config reflex_service reflex_lcmtypes OPTIONS -O2)

# Benchmark (not a test): per-sample detector step, median us.
add_executable(bench-detector bench_detector.cpp)
target_link_libraries(bench-detector PRIVATE reflex_core reflex_cli)
target_compile_options(bench-detector PRIVATE -O2)
