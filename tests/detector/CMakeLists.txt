add_executable(test_detector test_direct_method.cpp test_momentum_observer.cpp test_thresholds.cpp
               test_isolation.cpp test_detector_core.cpp test_detector_node.cpp)
target_link_libraries(test_detector PRIVATE reflex_detector_node reflex_catch_main)
target_include_directories(test_detector PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(test_detector PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
catch_discover_tests(test_detector)
