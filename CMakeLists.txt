cmake_minimum_required(VERSION 3.16)
project(reflex VERSION 0.4.0 LANGUAGES C CXX)
include(GNUInstallDirs)
# The commit the build was configured at, for --version (reconfigure to refresh).
execute_process(COMMAND git -C ${CMAKE_SOURCE_DIR} describe --always --dirty --abbrev=12
                OUTPUT_VARIABLE REFLEX_GIT_DESCRIBE OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET RESULT_VARIABLE _git_rc)
if(NOT _git_rc EQUAL 0 OR NOT REFLEX_GIT_DESCRIBE)
  set(REFLEX_GIT_DESCRIBE "unknown")
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# LCM's generated C++ decodes doubles through int64_t pointers (lcm_coretypes.h); with strict
# aliasing GCC -O2 can read back zeros. Every target may include LCM types, so disable it globally.
add_compile_options(-fno-strict-aliasing)

# LCM 1.5.3 through its own CMake config: -Dlcm_DIR=... where given, else the project's .venv
# (PyPI wheel lcm==1.5.3); never Debian's liblcm 1.3.1.
set(REFLEX_VENV "${CMAKE_SOURCE_DIR}/.venv" CACHE PATH "virtualenv with the lcm wheel")
if(NOT lcm_DIR)
  file(GLOB _lcm_cfg "${REFLEX_VENV}/lib/python3*/site-packages/lib/lcm/cmake/lcmConfig.cmake")
  if(NOT _lcm_cfg)
    message(FATAL_ERROR "lcmConfig.cmake not found under ${REFLEX_VENV}: run tools/setup.sh (make test does) "
                        "or pass -Dlcm_DIR=<dir of lcmConfig.cmake>")
  endif()
  list(GET _lcm_cfg 0 _lcm_cfg)
  get_filename_component(_lcm_dir "${_lcm_cfg}" DIRECTORY)
  set(lcm_DIR "${_lcm_dir}" CACHE PATH "directory of LCM 1.5.3's lcmConfig.cmake")
endif()
find_package(lcm 1.5.3 REQUIRED CONFIG)
include(${LCM_USE_FILE})
# Installed programs keep the run path to liblcm (the wheel's lib directory), so they run without
# LD_LIBRARY_PATH.
get_target_property(_lcm_so lcm IMPORTED_LOCATION_RELEASE)
if(_lcm_so)
  get_filename_component(_lcm_libdir "${_lcm_so}" DIRECTORY)
  set(CMAKE_INSTALL_RPATH "${_lcm_libdir}")
endif()
find_package(Java 11 REQUIRED COMPONENTS Development)
include(UseJava)

# What to build besides the model, the algorithms, the messages and the four pipeline services.
option(REFLEX_BUILD_SIM "the MuJoCo bridge (simulated bench; needs libmujoco-dev)" ON)
option(REFLEX_BUILD_CALIB "reflex-calib (IMU mounting, dynamics identification; needs Ceres)" ON)
option(REFLEX_BUILD_TESTS "tests and benchmarks (need Catch2 v2, the simulator and reflex-calib)" ON)
if(REFLEX_BUILD_TESTS AND NOT (REFLEX_BUILD_SIM AND REFLEX_BUILD_CALIB))
  message(FATAL_ERROR "REFLEX_BUILD_TESTS=ON needs REFLEX_BUILD_SIM=ON and REFLEX_BUILD_CALIB=ON "
                      "(the tests run the simulated bench and the calibration); got SIM=${REFLEX_BUILD_SIM} "
                      "CALIB=${REFLEX_BUILD_CALIB}: add -DREFLEX_BUILD_TESTS=OFF")
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)
if(REFLEX_BUILD_TESTS)
  find_package(Catch2 2 REQUIRED)
endif()
if(REFLEX_BUILD_SIM)
  find_package(mujoco REQUIRED)
endif()
if(REFLEX_BUILD_CALIB)
  find_package(Ceres REQUIRED)
endif()

add_subdirectory(lcmtypes)
add_subdirectory(services)
if(REFLEX_BUILD_CALIB)
  add_subdirectory(calib)
endif()
if(REFLEX_BUILD_TESTS)
  enable_testing()
  include(CTest)
  include(Catch)
  add_subdirectory(tests)
endif()

# The installable part (docs/install.md): the model, the core algorithms and the message types as
# reflex::model, reflex::core and reflex::lcmtypes for find_package(reflex), with configs and
# robot files under share/reflex.
include(CMakePackageConfigHelpers)
install(EXPORT reflexTargets NAMESPACE reflex:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/reflex)
configure_package_config_file(cmake/reflexConfig.cmake.in ${CMAKE_BINARY_DIR}/reflexConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/reflex)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/reflexConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/reflexConfig.cmake ${CMAKE_BINARY_DIR}/reflexConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/reflex)
install(DIRECTORY config/ DESTINATION ${CMAKE_INSTALL_DATADIR}/reflex/config)
# The services and tools; relative config paths resolve below <prefix>/share/reflex.
set(_reflex_programs reflex-estimator reflex-detector reflex-safety reflex-record reflex-model-check)
if(REFLEX_BUILD_SIM)
  list(APPEND _reflex_programs reflex-bridge reflex-inproc)
endif()
if(REFLEX_BUILD_CALIB)
  list(APPEND _reflex_programs reflex-calib)
endif()
# The EtherCAT bring-up check (docs/ethercat.md), where SOEM was built. (The emulated bus is a
# test tool of the build tree: not installed.)
foreach(_p reflex-ethercat-check)
  if(TARGET ${_p})
    list(APPEND _reflex_programs ${_p})
    set_target_properties(${_p} PROPERTIES INSTALL_RPATH "")  # links no LCM: nothing to find
  endif()
endforeach()
install(TARGETS ${_reflex_programs} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
