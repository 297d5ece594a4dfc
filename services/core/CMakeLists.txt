# Pure C++17 + Eigen: the robot model and every algorithm. No LCM, no MuJoCo, no YAML.
# reflex_model: robot description, kinematics, dynamics (everything else builds on it).
add_library(reflex_model STATIC src/robot_config.cpp src/model.cpp)
target_include_directories(reflex_model PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(reflex_model PUBLIC Eigen3::Eigen)

# reflex_core: the algorithms (EKF, MO, direct method, detector, safety, trajectories, sensors).
file(GLOB REFLEX_CORE_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM REFLEX_CORE_SRC ${CMAKE_CURRENT_SOURCE_DIR}/src/robot_config.cpp
                                 ${CMAKE_CURRENT_SOURCE_DIR}/src/model.cpp)
if(REFLEX_CORE_SRC)
  add_library(reflex_core STATIC ${REFLEX_CORE_SRC})
  target_link_libraries(reflex_core PUBLIC reflex_model)
else()
  add_library(reflex_core INTERFACE)
  target_link_libraries(reflex_core INTERFACE reflex_model)
endif()

set_target_properties(reflex_model PROPERTIES EXPORT_NAME model)
set_target_properties(reflex_core PROPERTIES EXPORT_NAME core)
add_library(reflex::model ALIAS reflex_model)
add_library(reflex::core ALIAS reflex_core)
install(TARGETS reflex_model reflex_core EXPORT reflexTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
