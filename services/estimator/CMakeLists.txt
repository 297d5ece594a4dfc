# reflex-estimator: thin process around reflex::core::Estimator (EKF + kinematics + baseline).
# The node library is what the service tests drive over memq://.
add_library(reflex_estimator_svc STATIC estimator_node.cpp estimator_yaml.cpp)
target_include_directories(reflex_estimator_svc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_estimator_svc PUBLIC reflex_core reflex_config reflex_service reflex_lcmtypes)

add_executable(reflex-estimator main.cpp)
target_link_libraries(reflex-estimator PRIVATE reflex_estimator_svc)
target_compile_definitions(reflex-estimator PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# Benchmark (not a test): per-sample estimator step (FK + kinematics + EKF), median us.
add_executable(bench-estimator bench_estimator.cpp)
target_link_libraries(bench-estimator PRIVATE reflex_core)
target_include_directories(bench-estimator PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
