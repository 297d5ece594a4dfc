# reflex-inproc's library in-process (memq://, no network): a run's log is complete and readable,
# every sample is answered, two runs give the same messages, a log that cannot be written fails
# up front. The comparison against the four processes over udpm is test_inproc_equivalence.py.
get_filename_component(_repo "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
add_executable(test_inproc test_inproc.cpp)
target_compile_options(test_inproc PRIVATE -fno-strict-aliasing)
target_link_libraries(test_inproc PRIVATE reflex_inproc reflex_catch_main)
target_compile_definitions(test_inproc PRIVATE REFLEX_SOURCE_DIR="${_repo}")
catch_discover_tests(test_inproc)
