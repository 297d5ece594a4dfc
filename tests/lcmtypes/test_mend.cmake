# The build-time mend itself (lcmtypes/mend_lcm_decoders.cmake), on fresh lcm-gen output:
# it adds the checks, is idempotent, and fails loudly when the generated code is not the form it
# mends (as a new lcm version's would be), so the build cannot go on unmended.
#   cmake -DLCM_GEN=<lcm-gen> -DMEND=<script> -DLCM_DIR=<lcmtypes> -DWORK=<dir> -P test_mend.cmake
file(REMOVE_RECURSE "${WORK}")
file(MAKE_DIRECTORY "${WORK}")
execute_process(COMMAND "${LCM_GEN}" --cpp --cpp-hpath "${WORK}" "${LCM_DIR}/status_t.lcm"
                        "${LCM_DIR}/state_t.lcm" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "lcm-gen failed: ${rc}")
endif()

function(mend header expect_ok)
  execute_process(COMMAND "${CMAKE_COMMAND}" -DHEADER=${header} -P "${MEND}"
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(expect_ok AND NOT rc EQUAL 0)
    message(FATAL_ERROR "mend failed on ${header}: ${err}")
  elseif(NOT expect_ok AND rc EQUAL 0)
    message(FATAL_ERROR "mend accepted ${header}, whose decoder it cannot mend: ${out}")
  endif()
  set(mend_err "${err}" PARENT_SCOPE)
endfunction()

set(h "${WORK}/reflex/status_t.hpp")
file(READ "${h}" raw)
string(FIND "${raw}" "if(__service_len__ > maxlen - pos) return -1;" at)
if(at EQUAL -1)
  message(FATAL_ERROR "lcm-gen's raw status_t.hpp lacks the unmended check this test expects")
endif()
mend("${h}" TRUE)
file(READ "${h}" mended)
foreach(want "if(__service_len__ < 1 || __service_len__ > maxlen - pos) return -1;"
             "if(__elem_len < 1 || __elem_len > maxlen - pos) return -1;"
             "if(this->n_counters < 0 || this->n_counters > maxlen - pos) return -1;")
  string(FIND "${mended}" "${want}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "mended status_t.hpp lacks: ${want}")
  endif()
endforeach()
mend("${h}" TRUE)  # again: already mended, unchanged
file(READ "${h}" twice)
if(NOT twice STREQUAL mended)
  message(FATAL_ERROR "mending twice changed the header")
endif()

# Decoders of another form: a string check written differently, a count decoded differently.
string(REPLACE "> maxlen - pos) return -1;" ">= maxlen - pos + 1) return -1;" other "${raw}")
file(WRITE "${WORK}/other_string.hpp" "${other}")
mend("${WORK}/other_string.hpp" FALSE)
string(FIND "${mend_err}" "mended length checks" at)
if(at EQUAL -1)
  message(FATAL_ERROR "unexpected mend error: ${mend_err}")
endif()
file(READ "${WORK}/reflex/state_t.hpp" state)
string(REPLACE "&this->n_states, 1);\n    if(tlen < 0) return tlen; else pos += tlen;"
               "&this->n_states, 1);\n    if (tlen < 0) return tlen;\n    pos += tlen;" other "${state}")
file(WRITE "${WORK}/other_count.hpp" "${other}")
mend("${WORK}/other_count.hpp" FALSE)
string(FIND "${mend_err}" "array count 'n_states' was not found" at)
if(at EQUAL -1)
  message(FATAL_ERROR "unexpected mend error: ${mend_err}")
endif()
file(READ "${WORK}/other_count.hpp" after)
if(NOT after STREQUAL other)
  message(FATAL_ERROR "a failed mend modified the header")
endif()
message(STATUS "mend: adds the checks, idempotent, refuses decoders of another form")
