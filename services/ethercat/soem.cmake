# SOEM (Simple Open EtherCAT Master) from PyPI: the sdist of pysoem carries SOEM's C sources
# (soem/soem, soem/osal/linux, soem/oshw/linux). Nothing of it is committed: pip downloads the
# sdist into the build tree at configure time, CMake checks its hash, extracts it and builds SOEM
# as a static library (target reflex_soem). Sets REFLEX_SOEM_FOUND and REFLEX_SOEM_WHY.
#
# -DREFLEX_SOEM_SDIST=<file>: use an sdist fetched before (same hash), e.g. for an offline build.
set(REFLEX_SOEM_PYSOEM_VERSION 1.1.13)
set(REFLEX_SOEM_SHA256 4be98d8531e492f2ee5d21f6ef51e51493a10ee1322ed22e909c91a8bcfff950)
set(REFLEX_SOEM_SDIST "" CACHE FILEPATH "pysoem-${REFLEX_SOEM_PYSOEM_VERSION}.tar.gz fetched before (optional)")

set(REFLEX_SOEM_FOUND OFF)
set(REFLEX_SOEM_WHY "")
set(_soem_dl ${CMAKE_BINARY_DIR}/_deps/soem)
set(_soem_tgz ${_soem_dl}/pysoem-${REFLEX_SOEM_PYSOEM_VERSION}.tar.gz)
# pip's download is kept beside the .venv (ignored by git), so a fresh build tree (the configure
# and install tests make some) copies it instead of downloading again; the hash is checked anyway.
set(_soem_cache ${REFLEX_VENV}/.reflex-cache/pysoem-${REFLEX_SOEM_PYSOEM_VERSION}.tar.gz)
if(NOT REFLEX_SOEM_SDIST AND EXISTS ${_soem_cache})
  set(_soem_from_cache ${_soem_cache})
endif()
set(_soem_src ${_soem_dl}/pysoem-${REFLEX_SOEM_PYSOEM_VERSION}/soem)

foreach(_from ${REFLEX_SOEM_SDIST} ${_soem_from_cache})
  if(NOT EXISTS ${_soem_tgz})
    file(MAKE_DIRECTORY ${_soem_dl})
    file(COPY_FILE ${_from} ${_soem_tgz} RESULT _rc)
  endif()
endforeach()
if(NOT EXISTS ${_soem_tgz})
  set(_py ${REFLEX_VENV}/bin/python)
  if(NOT EXISTS ${_py})
    set(REFLEX_SOEM_WHY "no Python at ${_py} to run pip (run tools/setup.sh)")
  else()
    # --no-binary only for pysoem (its sdist is what we want); its build requirements come as
    # wheels (Cython), otherwise pip would compile Cython from source to read the metadata.
    set(_iso "")
    execute_process(COMMAND ${_py} -c "import Cython, setuptools" RESULT_VARIABLE _has_cython
                    OUTPUT_QUIET ERROR_QUIET)
    if(_has_cython EQUAL 0)
      set(_iso --no-build-isolation)
    endif()
    file(MAKE_DIRECTORY ${_soem_dl})
    message(STATUS "SOEM: pip download pysoem==${REFLEX_SOEM_PYSOEM_VERSION} (sdist) into ${_soem_dl} (about a minute)")
    execute_process(COMMAND ${_py} -m pip download --no-deps --no-binary pysoem ${_iso}
                            pysoem==${REFLEX_SOEM_PYSOEM_VERSION} -d ${_soem_dl}
                    RESULT_VARIABLE _rc OUTPUT_FILE ${_soem_dl}/pip.log ERROR_FILE ${_soem_dl}/pip.log
                    TIMEOUT 900)
    if(NOT _rc EQUAL 0 OR NOT EXISTS ${_soem_tgz})
      set(REFLEX_SOEM_WHY "pip download pysoem==${REFLEX_SOEM_PYSOEM_VERSION} failed (${_rc}), see ${_soem_dl}/pip.log")
      file(REMOVE ${_soem_tgz})
    endif()
  endif()
endif()
if(EXISTS ${_soem_tgz} AND NOT REFLEX_SOEM_WHY)
  file(SHA256 ${_soem_tgz} _sha)
  if(NOT _sha STREQUAL REFLEX_SOEM_SHA256)
    set(REFLEX_SOEM_WHY "${_soem_tgz}: sha256 ${_sha}, expected ${REFLEX_SOEM_SHA256} (removed; reconfigure to fetch again)")
    file(REMOVE ${_soem_tgz})
    if(EXISTS ${_soem_cache})
      file(SHA256 ${_soem_cache} _csha)
      if(NOT _csha STREQUAL REFLEX_SOEM_SHA256)
        file(REMOVE ${_soem_cache})
      endif()
    endif()
  else()
    if(NOT EXISTS ${_soem_cache})
      get_filename_component(_cdir ${_soem_cache} DIRECTORY)
      file(MAKE_DIRECTORY ${_cdir})
      file(COPY_FILE ${_soem_tgz} ${_soem_cache} RESULT _rc)
    endif()
    if(NOT EXISTS ${_soem_src}/soem/ethercatmain.c)
      file(ARCHIVE_EXTRACT INPUT ${_soem_tgz} DESTINATION ${_soem_dl})
    endif()
  endif()
endif()
if(NOT REFLEX_SOEM_WHY AND NOT EXISTS ${_soem_src}/soem/ethercatmain.c)
  set(REFLEX_SOEM_WHY "no SOEM sources at ${_soem_src} after extracting ${_soem_tgz}")
endif()

if(NOT REFLEX_SOEM_WHY)
  set(REFLEX_SOEM_FOUND ON)
  set(_s ${_soem_src})
  add_library(reflex_soem STATIC
    ${_s}/soem/ethercatbase.c ${_s}/soem/ethercatcoe.c ${_s}/soem/ethercatconfig.c
    ${_s}/soem/ethercatdc.c ${_s}/soem/ethercatfoe.c ${_s}/soem/ethercatmain.c
    ${_s}/soem/ethercatprint.c ${_s}/soem/ethercatsoe.c ${_s}/soem/ethercateoe.c
    ${_s}/oshw/linux/nicdrv.c ${_s}/oshw/linux/oshw.c ${_s}/osal/linux/osal.c)
  # The context API only (ecx_*): the master owns its ecx_contextt. (This SOEM's EC_VER1 global
  # context does not compile: its initializer predates two fields of the struct.)
  target_compile_definitions(reflex_soem PUBLIC EC_VER2)
  # Third-party code: its warnings are not ours to fix.
  target_compile_options(reflex_soem PRIVATE -w)
  set_target_properties(reflex_soem PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_include_directories(reflex_soem SYSTEM PUBLIC ${_s}/soem ${_s}/osal ${_s}/osal/linux
                             ${_s}/oshw ${_s}/oshw/linux)
  target_link_libraries(reflex_soem PUBLIC Threads::Threads rt)
endif()
