# reflex-ethercat-emu: the bench's slaves behind a network interface (raw socket; no SOEM).
add_library(reflex_ethercat_emu STATIC slaves.cpp plant.cpp)
target_include_directories(reflex_ethercat_emu PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_ethercat_emu PUBLIC reflex_ethercat)
add_executable(reflex-ethercat-emu main.cpp)
target_link_libraries(reflex-ethercat-emu PRIVATE reflex_ethercat_emu reflex_cli)
# The simulated world behind the bus (--scenario): the sim backend's MuJoCo bench and sensor
# models, and REFLEX_TRUTH over LCM. Only where the sim bridge is built (REFLEX_BUILD_SIM).
if(TARGET reflex_bridge)
  target_sources(reflex-ethercat-emu PRIVATE mujoco_plant.cpp)
  target_link_libraries(reflex-ethercat-emu PRIVATE reflex_bridge reflex_service)
  get_filename_component(_repo "${CMAKE_CURRENT_SOURCE_DIR}/../../.." ABSOLUTE)
  target_compile_definitions(reflex-ethercat-emu PRIVATE REFLEX_EMU_MUJOCO=1 REFLEX_SOURCE_DIR="${_repo}")
  target_compile_options(reflex-ethercat-emu PRIVATE -fno-strict-aliasing)
endif()
