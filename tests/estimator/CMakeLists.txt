# The estimator service over memq:// and the sim-log acceptance (test_estimator_sim.py); the
# filters and the estimator core are tested in tests/core.
if(TARGET reflex_estimator_svc)
  add_executable(test_estimator_service test_estimator_service.cpp)
  target_link_libraries(test_estimator_service PRIVATE reflex_estimator_svc reflex_catch_main)
  target_compile_definitions(test_estimator_service PRIVATE
    REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    REFLEX_ESTIMATOR_BIN="$<TARGET_FILE:reflex-estimator>")
  add_dependencies(test_estimator_service reflex-estimator)
  catch_discover_tests(test_estimator_service)
endif()
