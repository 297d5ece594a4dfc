# The EtherCAT backend of the bridge (robot::Backend on the SOEM master): no MuJoCo, no LCM.
add_library(reflex_ethercat_backend STATIC ethercat_backend.cpp)
target_include_directories(reflex_ethercat_backend PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_ethercat_backend PUBLIC reflex_robot reflex_ethercat_master)
target_compile_options(reflex_ethercat_backend PRIVATE -O2 -fno-strict-aliasing)
reflex_robot_check_no_mujoco(reflex_ethercat_backend)
# reflex-bridge --backend ethercat (the bridge is defined before this directory).
if(TARGET reflex-bridge)
  target_link_libraries(reflex-bridge PRIVATE reflex_ethercat_backend)
  target_compile_definitions(reflex-bridge PRIVATE REFLEX_HAVE_ETHERCAT=1)
endif()
