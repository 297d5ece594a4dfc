# reflex-model-check: a robot file checked against the model over its task space (IK/FK round
# trip, Jacobians against finite differences, M_x, singularity margins). A shipped program: built
# whatever the options and installed with the services (docs/install.md). It reads YAML, so it
# sits beside services/core, not in it; reflex_service resolves the robot file as the services do.
add_executable(reflex-model-check main.cpp)
target_link_libraries(reflex-model-check PRIVATE reflex_model reflex_config reflex_service)
target_compile_definitions(reflex-model-check PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
