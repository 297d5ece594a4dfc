# reflex-calib (Ceres): IMU mounting calibration, dynamics identification, thresholds.
# reflex_calib holds the algorithms and the CLI (tests run it in-process); the executable is a
# one-line main.
add_library(reflex_calib STATIC
  src/signal.cpp
  src/log_data.cpp
  src/trajectory.cpp
  src/imu_calib.cpp
  src/dyn_ident.cpp
  src/excitation.cpp
  src/cli.cpp)
target_include_directories(reflex_calib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(reflex_calib PUBLIC reflex_core reflex_config reflex_lcmtypes reflex_service reflex_detector_config lcm Ceres::ceres)
# LCM's generated C++ decodes double arrays through int64_t pointers (lcm_coretypes.h); with
# strict aliasing GCC -O2 may then read the value-initialised zeros instead (seen: joints_t
# decoded with q_a = 0). Everything that includes LCM types builds without strict aliasing.
target_compile_options(reflex_calib PUBLIC -fno-strict-aliasing)
# `thresholds --config` defaults to the repository's config/detector.yaml (relative paths allowed).
target_compile_definitions(reflex_calib PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(reflex-calib src/main.cpp)
target_link_libraries(reflex-calib PRIVATE reflex_calib)
