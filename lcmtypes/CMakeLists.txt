# Message contracts: generated at build time for C++, Python and Java. Nobody edits generated code.
file(GLOB REFLEX_LCM_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)

lcm_wrap_types(
  CPP_HEADERS reflex_cpp_headers
  PYTHON_SOURCES reflex_py_sources
  JAVA_SOURCES reflex_java_sources
  DESTINATION ${CMAKE_BINARY_DIR}/lcmgen
  ${REFLEX_LCM_FILES})

# lcm-gen 1.5.3's C++ decoders can be crashed by one datagram (a string length < 1, a negative
# array count): mend_lcm_decoders.cmake adds the missing checks to each header as a second step of
# lcm-gen's own command (APPEND), so every regeneration is mended, and fails the build if the
# generated code no longer has the form it mends. The Python and Java decoders raise instead.
foreach(_hdr IN LISTS reflex_cpp_headers)
  add_custom_command(OUTPUT ${_hdr} APPEND
    COMMAND ${CMAKE_COMMAND} -DHEADER=${_hdr} -P ${CMAKE_CURRENT_SOURCE_DIR}/mend_lcm_decoders.cmake
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mend_lcm_decoders.cmake)
endforeach()

# The channel list (channels.txt) as a C++ header beside the generated types.
include(${CMAKE_CURRENT_SOURCE_DIR}/channels.cmake)
set(REFLEX_CHANNELS_HEADER ${CMAKE_BINARY_DIR}/lcmgen/reflex/channels.h)
reflex_generate_channels(${CMAKE_CURRENT_SOURCE_DIR}/channels.txt ${REFLEX_CHANNELS_HEADER})

lcm_add_library(reflex_lcmtypes CPP ${reflex_cpp_headers})
target_include_directories(reflex_lcmtypes INTERFACE $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/lcmgen>)
target_link_libraries(reflex_lcmtypes INTERFACE lcm)

# The exported form (reflex::lcmtypes): lcm_add_library's target names build-tree paths, so the
# installed headers get a target of their own with build and install include paths.
add_library(reflex_msgs INTERFACE)
add_dependencies(reflex_msgs reflex_lcmtypes)
target_include_directories(reflex_msgs INTERFACE $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/lcmgen>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(reflex_msgs INTERFACE lcm)
target_compile_options(reflex_msgs INTERFACE -fno-strict-aliasing)  # see the top CMakeLists
set_target_properties(reflex_msgs PROPERTIES EXPORT_NAME lcmtypes)
add_library(reflex::lcmtypes ALIAS reflex_msgs)
install(TARGETS reflex_msgs EXPORT reflexTargets)
install(FILES ${reflex_cpp_headers} ${REFLEX_CHANNELS_HEADER} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/reflex)

# Python package `reflex` (the LCM package), put on .venv's path by tools/setup.sh.
add_custom_target(reflex_lcmtypes_py ALL DEPENDS ${reflex_py_sources})

# Java jar for lcm-spy (put on CLASSPATH by `reflex spy`).
get_target_property(_lcm_jar lcm-java JAR_FILE)
add_jar(reflex_lcmtypes_java ${reflex_java_sources}
        INCLUDE_JARS ${_lcm_jar}
        OUTPUT_NAME reflex_lcmtypes
        OUTPUT_DIR ${CMAKE_BINARY_DIR}/share/java)
