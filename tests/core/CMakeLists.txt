add_executable(test_core test_kinematics.cpp test_dynamics.cpp)
target_link_libraries(test_core PRIVATE reflex_model reflex_catch_main)
catch_discover_tests(test_core)

add_executable(bench-core bench_core.cpp)
target_link_libraries(bench-core PRIVATE reflex_model)

add_executable(reflex-model-check model_check.cpp)
target_link_libraries(reflex-model-check PRIVATE reflex_model reflex_config)

add_executable(test_stream_guard test_stream_guard.cpp)
target_link_libraries(test_stream_guard PRIVATE reflex_core reflex_catch_main)
catch_discover_tests(test_stream_guard)

add_executable(test_fields test_fields.cpp)
target_link_libraries(test_fields PRIVATE reflex_core reflex_catch_main)
catch_discover_tests(test_fields)
