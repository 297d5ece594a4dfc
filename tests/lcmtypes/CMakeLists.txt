# Message contracts: every type round-trips, truncated or foreign buffers and lying lengths and
# counts fail to decode cleanly (the mended decoders; lcm_layout.h aims at the fields).
add_executable(test_lcmtypes test_lcmtypes.cpp)
target_link_libraries(test_lcmtypes PRIVATE reflex_lcmtypes reflex_catch_main)
catch_discover_tests(test_lcmtypes)

# bench-fuzz: the generated decoders (mended by lcmtypes/mend_lcm_decoders.cmake) and the checked
# log reader fed mutated input under AddressSanitizer + UndefinedBehaviorSanitizer. Only this
# target is instrumented (the log reader's source is compiled into it); the rest of the build is
# unchanged. `make test` runs a short pass, `make bench` / build/bin/bench-fuzz the long one.
set(REFLEX_FUZZ_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all
    -fno-omit-frame-pointer)
add_executable(bench-fuzz fuzz_decoders.cpp ${CMAKE_SOURCE_DIR}/services/common/src/log_reader.cpp)
target_include_directories(bench-fuzz PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                           ${CMAKE_SOURCE_DIR}/services/common/include)
target_link_libraries(bench-fuzz PRIVATE reflex_lcmtypes reflex_cli)  # generated headers only, and the flag parser
target_compile_options(bench-fuzz PRIVATE ${REFLEX_FUZZ_SANITIZE} -O1 -g)
target_link_options(bench-fuzz PRIVATE ${REFLEX_FUZZ_SANITIZE})

add_test(NAME lcmtypes.fuzz_short COMMAND bench-fuzz --per-type 50000 --log-files 2000)
set_tests_properties(lcmtypes.fuzz_short PROPERTIES
  ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:halt_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")

# The mend script on fresh lcm-gen output: adds the checks, idempotent, fails on another form.
add_test(NAME lcmtypes.mend_script
         COMMAND ${CMAKE_COMMAND} -DLCM_GEN=$<TARGET_FILE:lcm-gen>
                 -DMEND=${CMAKE_SOURCE_DIR}/lcmtypes/mend_lcm_decoders.cmake
                 -DLCM_DIR=${CMAKE_SOURCE_DIR}/lcmtypes -DWORK=${CMAKE_CURRENT_BINARY_DIR}/mend_test
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/test_mend.cmake)
