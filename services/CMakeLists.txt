add_subdirectory(core)
add_subdirectory(config)
add_subdirectory(common)
# The robot side without a simulator (sample loop, executor, backend interface): always built.
add_subdirectory(robot)
# reflex-model-check (model + robot file): shipped, always built.
add_subdirectory(model_check)
# A service: its node library (what the service tests drive over memq://; reflex-inproc links
# them all) and its thin main.cpp, which may name config files relative to the repository root.
#   reflex_add_service(<program> <library> SOURCES <library sources> LINK <libraries>
#                      [OPTIONS <the library's compile options>] [MAIN_OPTIONS <the main's>])
function(reflex_add_service program library)
  cmake_parse_arguments(S "" "" "SOURCES;LINK;OPTIONS;MAIN_OPTIONS" ${ARGN})
  add_library(${library} STATIC ${S_SOURCES})
  target_include_directories(${library} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${library} PUBLIC ${S_LINK})
  target_compile_options(${library} PRIVATE ${S_OPTIONS})
  add_executable(${program} main.cpp)
  target_compile_options(${program} PRIVATE ${S_MAIN_OPTIONS})
  target_link_libraries(${program} PRIVATE ${library})
  target_compile_definitions(${program} PRIVATE REFLEX_SOURCE_DIR="${REFLEX_REPO_DIR}")
endfunction()
get_filename_component(REFLEX_REPO_DIR "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)

foreach(svc bridge estimator detector safety recorder inproc ethercat)
  if((svc STREQUAL "bridge" OR svc STREQUAL "inproc") AND NOT REFLEX_BUILD_SIM)
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${svc}/CMakeLists.txt)
    add_subdirectory(${svc})
  endif()
endforeach()
