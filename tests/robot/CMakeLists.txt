# reflex_robot without a simulator (memq://, in-process): the loop, executor, answers and watchdog
# against a rigid-model backend. Links only reflex_robot (+ Catch2): proof that the robot side
# builds and runs without MuJoCo; the second test checks the linked executable has no libmujoco.
get_filename_component(_repo "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
add_executable(test_robot test_robot_loop.cpp)
target_link_libraries(test_robot PRIVATE reflex_robot reflex_catch_main)
target_compile_definitions(test_robot PRIVATE REFLEX_SOURCE_DIR="${_repo}")
catch_discover_tests(test_robot)
add_test(NAME robot_links_no_mujoco
         COMMAND sh -c "if ldd \"$1\" | grep -i mujoco; then echo 'test_robot links MuJoCo'; exit 1; fi; nm -C \"$1\" | grep -q 'reflex::robot::RobotLoop::run' || { echo 'no RobotLoop in test_robot'; exit 1; }"
                 sh $<TARGET_FILE:test_robot>)
