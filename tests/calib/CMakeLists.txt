# reflex-calib tests: synthetic LCM logs written in the test (tests/calib/synth.h).
foreach(t signal imu dynamics cli excitation)
  add_executable(test_calib_${t} test_calib_${t}.cpp)
  target_link_libraries(test_calib_${t} PRIVATE reflex_calib reflex_catch_main)
  target_include_directories(test_calib_${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  catch_discover_tests(test_calib_${t})
endforeach()
