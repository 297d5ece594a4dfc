# Pure C++17 + Eigen: the robot model and every algorithm. No LCM, no MuJoCo, no YAML.
file(GLOB REFLEX_CORE_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(reflex_core STATIC ${REFLEX_CORE_SRC})
target_include_directories(reflex_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(reflex_core PUBLIC Eigen3::Eigen)
target_compile_options(reflex_core PRIVATE -O2)
