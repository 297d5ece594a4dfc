# reflex-bridge: MuJoCo 2.2 simulation of the bench (the only place MuJoCo is used).
# Debian's mujoco target lists /usr/include/libqhull_r/, which does not exist here: drop it.
get_target_property(_mj_inc mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
list(FILTER _mj_inc EXCLUDE REGEX "qhull")
set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_mj_inc}")
# The sim backend (MuJoCo bench, sensor models, fault drills, truth) on top of reflex_robot.
add_library(reflex_bridge STATIC sim.cpp sim_backend.cpp bridge.cpp)
target_include_directories(reflex_bridge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_bridge PUBLIC reflex_robot reflex_core reflex_config reflex_service reflex_lcmtypes
                      mujoco::mujoco)
# -fno-strict-aliasing: lcm-gen's decoders type-pun doubles through int64 (see tests/bridge).
target_compile_options(reflex_bridge PRIVATE -O2 -fno-strict-aliasing)

add_executable(reflex-bridge main.cpp)
target_compile_options(reflex-bridge PRIVATE -fno-strict-aliasing)
target_link_libraries(reflex-bridge PRIVATE reflex_bridge)
get_filename_component(_repo "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
target_compile_definitions(reflex-bridge PRIVATE REFLEX_SOURCE_DIR="${_repo}")
