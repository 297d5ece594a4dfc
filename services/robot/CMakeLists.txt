# reflex_robot: the robot side of the pipeline without a simulator (docs/design.md, "Robot side and
# backends"): scenario reading, trajectory building, the reaction executor (Motion), the sample
# loop with answer bookkeeping, watchdog and status, and the Backend interface a robot driver
# implements. The sim backend (services/bridge) and hardware backends link it.
add_library(reflex_robot STATIC scenario.cpp motion.cpp robot_loop.cpp)
target_include_directories(reflex_robot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_robot PUBLIC reflex_core reflex_config reflex_service reflex_lcmtypes)
target_compile_options(reflex_robot PRIVATE -O2 -fno-strict-aliasing)
# The ISO/TS 15066 body-region table (config/iso_ts15066_regions.yaml) is found there if not installed.
get_filename_component(_repo "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
target_compile_definitions(reflex_robot PRIVATE REFLEX_SOURCE_DIR="${_repo}")

# A hardware build has no MuJoCo: refuse any dependency on it, direct or through a linked target.
function(reflex_robot_check_no_mujoco tgt)
  get_target_property(_libs ${tgt} LINK_LIBRARIES)
  foreach(l IN LISTS _libs)
    if(l MATCHES "[Mm]u[Jj]o[Cc]o")
      message(FATAL_ERROR "reflex_robot must not link MuJoCo (via ${tgt}: ${l}); the sim backend "
                          "belongs in services/bridge")
    endif()
    if(TARGET ${l} AND NOT l STREQUAL tgt)
      get_target_property(_imp ${l} IMPORTED)
      if(NOT _imp)
        reflex_robot_check_no_mujoco(${l})
      endif()
    endif()
  endforeach()
endfunction()
reflex_robot_check_no_mujoco(reflex_robot)
