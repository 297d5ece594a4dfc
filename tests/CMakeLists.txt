# Tests mirror the source tree (tests/<dir> tests services/<dir> or <dir>; services/core in
# tests/core; test_source_mirror.py checks it); each folder registers its Catch2 cases with
# catch_discover_tests. Helpers shared by several folders are in support/, on every test's path.
add_library(reflex_catch_main STATIC catch_main.cpp)
target_link_libraries(reflex_catch_main PUBLIC Catch2::Catch2)
target_include_directories(reflex_catch_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
foreach(d core config common lcmtypes robot bridge estimator detector safety calib recorder inproc ethercat)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${d}/CMakeLists.txt)
    add_subdirectory(${d})
  endif()
endforeach()

# The installed package: cmake --install into a temporary prefix, then a downstream project
# (tests/install/downstream) finds it with find_package(reflex), builds and runs.
add_test(NAME install_downstream_find_package
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/test_install.sh ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR} ${lcm_DIR})
add_test(NAME build_options_minimal_configure
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/test_options.sh ${CMAKE_SOURCE_DIR} ${REFLEX_VENV})
