# reflex-estimator: thin process around reflex::core::Estimator (EKF + kinematics + baseline).
# The node library is what the service tests drive over memq://.
reflex_add_service(reflex-estimator reflex_estimator_svc SOURCES estimator_node.cpp estimator_yaml.cpp
                   LINK reflex_core reflex_config reflex_service reflex_lcmtypes)

# Benchmark (not a test): per-sample estimator step (FK + kinematics + EKF), median us.
add_executable(bench-estimator bench_estimator.cpp)
target_link_libraries(bench-estimator PRIVATE reflex_core reflex_cli)
target_include_directories(bench-estimator PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
