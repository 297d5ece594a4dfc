# Estimator: EKF, UKF and baseline (core), estimator behaviour, allocation check, synthetic end-to-end,
# the service over memq://, and the sim-log acceptance (skipped until a log exists).
foreach(t test_ekf test_ukf test_estimator test_alloc test_estimator_e2e)
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE reflex_core reflex_catch_main)
  target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  catch_discover_tests(${t})
endforeach()
if(TARGET reflex_estimator_svc)
  add_executable(test_estimator_service test_estimator_service.cpp)
  target_link_libraries(test_estimator_service PRIVATE reflex_estimator_svc reflex_catch_main)
  target_include_directories(test_estimator_service PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(test_estimator_service PRIVATE
    REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    REFLEX_ESTIMATOR_BIN="$<TARGET_FILE:reflex-estimator>")
  add_dependencies(test_estimator_service reflex-estimator)
  catch_discover_tests(test_estimator_service)
endif()
