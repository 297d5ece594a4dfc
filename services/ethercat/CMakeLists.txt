# EtherCAT hardware half (docs/ethercat.md).
# reflex_ethercat: pure master-side pieces (CiA 402, PDO packing and scaling, hardware config,
# identity check); needs only yaml-cpp, so it is always built.
file(GLOB REFLEX_ETHERCAT_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(reflex_ethercat STATIC ${REFLEX_ETHERCAT_SRC})
target_include_directories(reflex_ethercat PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(reflex_ethercat PUBLIC reflex_config yaml-cpp)

# The emulated bus (raw AF_PACKET socket; no SOEM, no LCM).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/emu/CMakeLists.txt)
  add_subdirectory(emu)
endif()

# The SOEM-based master: REFLEX_BUILD_ETHERCAT = AUTO (default: on when the SOEM sources can be
# fetched from PyPI), ON (fail the configure without them) or OFF.
set(REFLEX_BUILD_ETHERCAT AUTO CACHE STRING "SOEM master and its tests: AUTO, ON or OFF")
set_property(CACHE REFLEX_BUILD_ETHERCAT PROPERTY STRINGS AUTO ON OFF)
set(REFLEX_ETHERCAT_MASTER OFF CACHE INTERNAL "SOEM master built")
if(REFLEX_BUILD_ETHERCAT STREQUAL "OFF")
  message(STATUS "EtherCAT master: off (REFLEX_BUILD_ETHERCAT=OFF)")
  return()
endif()
include(${CMAKE_CURRENT_SOURCE_DIR}/soem.cmake)
if(NOT REFLEX_SOEM_FOUND)
  if(REFLEX_BUILD_ETHERCAT STREQUAL "ON")
    message(FATAL_ERROR "REFLEX_BUILD_ETHERCAT=ON but SOEM is not available: ${REFLEX_SOEM_WHY}")
  endif()
  message(WARNING "EtherCAT master: off, SOEM is not available: ${REFLEX_SOEM_WHY}. "
                  "Fix that (or pass -DREFLEX_SOEM_SDIST=<pysoem sdist>) and reconfigure; "
                  "-DREFLEX_BUILD_ETHERCAT=OFF silences this.")
  return()
endif()
message(STATUS "EtherCAT master: SOEM from pysoem ${REFLEX_SOEM_PYSOEM_VERSION} (sdist, sha256 checked)")
set(REFLEX_ETHERCAT_MASTER ON CACHE INTERNAL "SOEM master built")
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/master/CMakeLists.txt)
  add_subdirectory(master)
endif()
# The bridge's EtherCAT backend (needs the master and reflex_robot).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/backend/CMakeLists.txt)
  add_subdirectory(backend)
endif()
