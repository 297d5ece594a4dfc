# Generates reflex/channels.h from lcmtypes/channels.txt (the one channel list, see there).
# Usage: reflex_generate_channels(<channels.txt> <output header>); re-run by CMake when the list
# changes (CMAKE_CONFIGURE_DEPENDS), the header rewritten only when its text changes. Also usable
# in script mode (cmake -DLIST=.. -DOUT=.. -DTYPES_DIR=.. -P channels.cmake), as the tests do.

if(CMAKE_SCRIPT_MODE_FILE)
  cmake_minimum_required(VERSION 3.16)  # the project's policies (IN_LIST) in script mode too
endif()

# The sources that sign messages, index = reflex::service::Source value (auth.h): the header
# carries this list and auth.cpp refuses to compile if it differs from its enum's names.
set(REFLEX_CHANNEL_SOURCES none bridge estimator detector safety operator)

function(reflex_generate_channels list_file out_header)
  if(NOT CMAKE_SCRIPT_MODE_FILE)
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${list_file})
  endif()
  if(NOT DEFINED REFLEX_TYPES_DIR)
    set(REFLEX_TYPES_DIR ${CMAKE_CURRENT_SOURCE_DIR})
  endif()
  set(_known ${REFLEX_CHANNEL_SOURCES})
  list(REMOVE_ITEM _known none)
  string(REPLACE ";" ", " _known_text "${_known}")
  file(STRINGS ${list_file} _lines)
  set(_decl "")
  set(_table "")
  set(_names "")
  set(_n 0)
  set(_ln 0)
  foreach(_line IN LISTS _lines)
    math(EXPR _ln "${_ln} + 1")
    string(STRIP "${_line}" _line)
    if(_line STREQUAL "" OR _line MATCHES "^#")
      continue()
    endif()
    if(NOT _line MATCHES "^([a-z][a-z0-9_]*)[ \t]+(REFLEX_[A-Z0-9_]+)[ \t]+([a-z][a-z0-9_]*_t)[ \t]+([a-z][a-z,]*)$")
      message(FATAL_ERROR "${list_file}:${_ln}: expected `name REFLEX_CHANNEL type_t publisher[,publisher...]`, got '${_line}'")
    endif()
    set(_name ${CMAKE_MATCH_1})
    set(_chan ${CMAKE_MATCH_2})
    set(_type ${CMAKE_MATCH_3})
    set(_pubs ${CMAKE_MATCH_4})
    if(_name IN_LIST _names)
      message(FATAL_ERROR "${list_file}:${_ln}: channel name '${_name}' twice")
    endif()
    list(APPEND _names ${_name})
    if(NOT EXISTS ${REFLEX_TYPES_DIR}/${_type}.lcm)
      message(FATAL_ERROR "${list_file}:${_ln}: channel ${_chan}: no message type ${_type} (lcmtypes/${_type}.lcm)")
    endif()
    # publishers -> bit (1 << Source) each, as Authenticator checks them
    string(REPLACE "," ";" _publist "${_pubs}")
    set(_bits 0)
    set(_seen "")
    foreach(_p IN LISTS _publist)
      list(FIND REFLEX_CHANNEL_SOURCES "${_p}" _i)
      if(_p STREQUAL "" OR _p STREQUAL "none" OR _i LESS 0)
        message(FATAL_ERROR "${list_file}:${_ln}: channel ${_chan}: publisher '${_p}': expected one of ${_known_text}")
      endif()
      if(_p IN_LIST _seen)
        message(FATAL_ERROR "${list_file}:${_ln}: channel ${_chan}: publisher '${_p}' twice")
      endif()
      list(APPEND _seen ${_p})
      math(EXPR _bits "${_bits} | (1 << ${_i})")
    endforeach()
    # joints -> kJoints, bench_latency -> kBenchLatency
    string(REPLACE "_" ";" _parts ${_name})
    set(_k "k")
    foreach(_p IN LISTS _parts)
      string(SUBSTRING ${_p} 0 1 _h)
      string(TOUPPER ${_h} _h)
      string(SUBSTRING ${_p} 1 -1 _t)
      string(APPEND _k "${_h}${_t}")
    endforeach()
    string(APPEND _decl "inline constexpr const char* ${_k} = \"${_chan}\";\n")
    string(APPEND _table "    {\"${_name}\", \"${_chan}\", \"${_type}\", \"${_pubs}\", ${_bits}u},\n")
    math(EXPR _n "${_n} + 1")
  endforeach()
  set(_srcs "")
  foreach(_s IN LISTS REFLEX_CHANNEL_SOURCES)
    string(APPEND _srcs "\"${_s}\", ")
  endforeach()
  string(REGEX REPLACE ", $" "" _srcs "${_srcs}")
  list(LENGTH REFLEX_CHANNEL_SOURCES _nsrc)
  set(_text "// Generated from lcmtypes/channels.txt by lcmtypes/channels.cmake: edit the list, not this.
#pragma once

#include <cstdint>

namespace reflex::service::channel {
${_decl}
// Source names by reflex::service::Source value (auth.cpp checks them against its enum).
inline constexpr int kNumSources = ${_nsrc};
inline constexpr const char* kSourceNames[kNumSources] = {${_srcs}};

struct Entry {
  const char* name;        // e.g. \"joints\"
  const char* channel;     // e.g. \"REFLEX_JOINTS\"
  const char* type;        // message type, e.g. \"joints_t\"
  const char* publishers;  // who may sign it, e.g. \"bridge\"
  std::uint32_t sources;   // the same as bits, 1 << Source per publisher (auth's allowed_sources)
};
inline constexpr int kCount = ${_n};
inline constexpr Entry kAll[kCount] = {
${_table}};
}  // namespace reflex::service::channel
")
  if(EXISTS ${out_header})
    file(READ ${out_header} _old)
  else()
    set(_old "")
  endif()
  if(NOT _old STREQUAL _text)
    file(WRITE ${out_header} "${_text}")
  endif()
endfunction()

if(CMAKE_SCRIPT_MODE_FILE AND DEFINED LIST AND DEFINED OUT)
  if(DEFINED TYPES_DIR)
    set(REFLEX_TYPES_DIR ${TYPES_DIR})
  endif()
  reflex_generate_channels(${LIST} ${OUT})
endif()
