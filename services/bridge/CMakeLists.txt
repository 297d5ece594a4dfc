# reflex-bridge: MuJoCo 2.2 simulation of the bench (the only place MuJoCo is used).
# Debian's mujoco target lists /usr/include/libqhull_r/, which does not exist here: drop it.
get_target_property(_mj_inc mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
list(FILTER _mj_inc EXCLUDE REGEX "qhull")
set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_mj_inc}")
# The sim backend (MuJoCo bench, sensor models, fault drills, truth) on top of reflex_robot.
# -fno-strict-aliasing: lcm-gen's decoders type-pun doubles through int64 (see tests/bridge).
reflex_add_service(reflex-bridge reflex_bridge SOURCES sim.cpp sim_backend.cpp bridge.cpp
                   LINK reflex_robot reflex_core reflex_config reflex_service reflex_lcmtypes mujoco::mujoco
                   OPTIONS -O2 -fno-strict-aliasing MAIN_OPTIONS -fno-strict-aliasing)
