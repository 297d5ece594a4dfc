# The EtherCAT half (docs/ethercat.md): pure master-side pieces.
add_executable(test_ethercat test_cia402.cpp test_pdo.cpp test_hardware_config.cpp test_emulator.cpp)
target_link_libraries(test_ethercat PRIVATE reflex_ethercat reflex_ethercat_emu reflex_catch_main)
target_compile_definitions(test_ethercat PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
catch_discover_tests(test_ethercat)

# End to end over veth in a private network namespace (needs the SOEM master).
if(REFLEX_ETHERCAT_MASTER)
  add_executable(test_ethercat_bus test_ethercat_bus.cpp test_master_alloc.cpp test_ethercat_backend_start.cpp)
  target_link_libraries(test_ethercat_bus PRIVATE reflex_ethercat_master reflex_ethercat_backend reflex_catch_main)
  target_compile_definitions(test_ethercat_bus PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    REFLEX_BIN_DIR="$<TARGET_FILE_DIR:reflex-ethercat-emu>")
  add_dependencies(test_ethercat_bus reflex-ethercat-emu)
  catch_discover_tests(test_ethercat_bus)
endif()

if(REFLEX_ETHERCAT_MASTER)
  # The 1 kHz cycle over veth: cycle time and jitter (a benchmark, not a test).
  add_executable(bench-ethercat bench_ethercat.cpp)
  target_link_libraries(bench-ethercat PRIVATE reflex_ethercat_master reflex_cli)
  target_compile_definitions(bench-ethercat PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    REFLEX_BIN_DIR="$<TARGET_FILE_DIR:reflex-ethercat-emu>")
  add_dependencies(bench-ethercat reflex-ethercat-emu)
endif()
