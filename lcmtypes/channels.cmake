# Generates reflex/channels.h from lcmtypes/channels.txt (the one channel list, see there).
# Usage: reflex_generate_channels(<channels.txt> <output header>); re-run by CMake when the list
# changes (CMAKE_CONFIGURE_DEPENDS), the header rewritten only when its text changes.
function(reflex_generate_channels list_file out_header)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${list_file})
  file(STRINGS ${list_file} _lines)
  set(_decl "")
  set(_table "")
  set(_names "")
  set(_n 0)
  foreach(_line IN LISTS _lines)
    string(STRIP "${_line}" _line)
    if(_line STREQUAL "" OR _line MATCHES "^#")
      continue()
    endif()
    if(NOT _line MATCHES "^([a-z][a-z0-9_]*)[ \t]+(REFLEX_[A-Z0-9_]+)[ \t]+([a-z][a-z0-9_]*_t)$")
      message(FATAL_ERROR "${list_file}: expected `name REFLEX_CHANNEL type_t`, got '${_line}'")
    endif()
    set(_name ${CMAKE_MATCH_1})
    set(_chan ${CMAKE_MATCH_2})
    set(_type ${CMAKE_MATCH_3})
    if(_name IN_LIST _names)
      message(FATAL_ERROR "${list_file}: channel name '${_name}' twice")
    endif()
    list(APPEND _names ${_name})
    if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_type}.lcm)
      message(FATAL_ERROR "${list_file}: channel ${_chan}: no message type ${_type} (lcmtypes/${_type}.lcm)")
    endif()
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
    string(APPEND _table "    {\"${_name}\", \"${_chan}\", \"${_type}\"},\n")
    math(EXPR _n "${_n} + 1")
  endforeach()
  set(_text "// Generated from lcmtypes/channels.txt by lcmtypes/channels.cmake: edit the list, not this.
#pragma once

namespace reflex::service::channel {
${_decl}
struct Entry {
  const char* name;     // e.g. \"joints\"
  const char* channel;  // e.g. \"REFLEX_JOINTS\"
  const char* type;     // message type, e.g. \"joints_t\"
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
