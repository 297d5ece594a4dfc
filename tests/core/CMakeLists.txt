# services/core: the model and every algorithm, whichever service uses it (README, Layout).
add_executable(test_core test_kinematics.cpp test_dynamics.cpp)
target_link_libraries(test_core PRIVATE reflex_model reflex_catch_main)
catch_discover_tests(test_core)

add_executable(test_stream_guard test_stream_guard.cpp)
target_link_libraries(test_stream_guard PRIVATE reflex_core reflex_catch_main)
catch_discover_tests(test_stream_guard)

add_executable(test_fields test_fields.cpp)
target_link_libraries(test_fields PRIVATE reflex_core reflex_catch_main)
catch_discover_tests(test_fields)

# Sensor models (core/sensor_model.h: noise, bias, quantisation; what the sim bridge applies).
add_executable(test_sensors test_sensors.cpp)
target_link_libraries(test_sensors PRIVATE reflex_core reflex_catch_main)
catch_discover_tests(test_sensors)

# Estimation: EKF, UKF and the numerical baseline's filter, the estimator (kinematics + filter +
# baseline) behaviour, no allocation per sample (replaces operator new: an executable of its own,
# as test_core's dynamics), the synthetic end-to-end run (tests/support/estimator_synth.h).
foreach(t test_ekf test_ukf test_estimator test_estimator_alloc test_estimator_e2e)
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE reflex_core reflex_catch_main)
  catch_discover_tests(${t})
endforeach()

# Detection: direct method (eq. 5), momentum observer (eq. 3), thresholds, isolation, the
# detector core (tests/support/detector_synth.h: exact torques for a known wrench).
add_executable(test_detection test_direct_method.cpp test_momentum_observer.cpp test_thresholds.cpp
               test_isolation.cpp test_detector_core.cpp)
target_link_libraries(test_detection PRIVATE reflex_core reflex_catch_main)
catch_discover_tests(test_detection)

# The safety state machine: every transition, the latch, its own deadlines and input plausibility.
add_executable(test_safety_machine test_safety_machine.cpp test_safety_deadline.cpp)
target_link_libraries(test_safety_machine PRIVATE reflex_core reflex_catch_main)
catch_discover_tests(test_safety_machine)

# Benchmark (not a test): per-sample model work of the 1 kHz path.
add_executable(bench-core bench_core.cpp)
target_link_libraries(bench-core PRIVATE reflex_model reflex_cli)
