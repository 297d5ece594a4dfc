# The EtherCAT half (docs/ethercat.md): pure master-side pieces.
add_executable(test_ethercat test_cia402.cpp test_pdo.cpp test_hardware_config.cpp)
target_link_libraries(test_ethercat PRIVATE reflex_ethercat reflex_catch_main)
target_compile_definitions(test_ethercat PRIVATE REFLEX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
catch_discover_tests(test_ethercat)
