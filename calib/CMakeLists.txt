# reflex-calib (Ceres): added by the calibration work.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src)
  include(${CMAKE_CURRENT_SOURCE_DIR}/calib.cmake OPTIONAL)
endif()
