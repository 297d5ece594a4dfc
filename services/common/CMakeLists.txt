# The command-line grammar of every program (cli.h): no LCM, so the offline tools link it alone.
add_library(reflex_cli STATIC src/cli.cpp)
target_include_directories(reflex_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(reflex_cli PRIVATE REFLEX_VERSION="${PROJECT_VERSION}"
                           REFLEX_GIT="${REFLEX_GIT_DESCRIBE}")

# Runtime shared by the service processes (flags, LCM poll loop, status).
find_package(PkgConfig REQUIRED)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)
add_library(reflex_service STATIC src/runtime.cpp src/run_loop.cpp src/channel_filter.cpp src/auth.cpp src/log_reader.cpp)
target_include_directories(reflex_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(reflex_service PUBLIC reflex_cli reflex_lcmtypes reflex_config lcm Threads::Threads PkgConfig::SODIUM)
