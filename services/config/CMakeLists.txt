# YAML configuration on top of the core's config structs (start-up only).
file(GLOB REFLEX_CONFIG_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(reflex_config STATIC ${REFLEX_CONFIG_SRC})
target_include_directories(reflex_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(reflex_config PUBLIC reflex_model yaml-cpp)
