# A project outside reflex that uses its installed C++ package (tests/install/test_install.sh).
cmake_minimum_required(VERSION 3.16)
project(reflex_downstream CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(reflex 0.4 REQUIRED)
add_executable(use_reflex main.cpp)
target_link_libraries(use_reflex PRIVATE reflex::core reflex::lcmtypes)
target_compile_definitions(use_reflex PRIVATE REFLEX_DATA_DIR="${REFLEX_DATA_DIR}")
