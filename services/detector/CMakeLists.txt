# reflex-detector: thin process around reflex::core::Detector (direct method, MO bank, thresholds,
# isolation, classification). The node library is what the service tests drive over memq://.
# The config reader and the offline threshold derivation (threshold_logs.h, the one derivation:
# `reflex-calib thresholds` runs it) are a library of their own: calib links it without the node.
add_library(reflex_detector_config STATIC detector_yaml.cpp threshold_logs.cpp)
target_include_directories(reflex_detector_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_detector_config PUBLIC reflex_core reflex_config reflex_service reflex_lcmtypes)
target_compile_options(reflex_detector_config PUBLIC -fno-strict-aliasing)  # LCM types (calib/CMakeLists.txt)

add_library(reflex_detector_node STATIC detector_node.cpp)
target_include_directories(reflex_detector_node PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_detector_node PUBLIC reflex_detector_config reflex_core reflex_config reflex_service reflex_lcmtypes)
target_compile_options(reflex_detector_node PRIVATE -O2)

add_executable(reflex-detector main.cpp)
target_link_libraries(reflex-detector PRIVATE reflex_detector_node)
target_compile_definitions(reflex-detector PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# Benchmark (not a test): per-sample detector step, median us.
add_executable(bench-detector bench_detector.cpp)
target_link_libraries(bench-detector PRIVATE reflex_core)
target_compile_options(bench-detector PRIVATE -O2)
