# The SOEM-based master (only with REFLEX_BUILD_ETHERCAT) and its programs.
add_library(reflex_ethercat_master STATIC master.cpp)
target_include_directories(reflex_ethercat_master PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reflex_ethercat_master PUBLIC reflex_ethercat PRIVATE reflex_soem)
add_executable(reflex-ethercat-check check_main.cpp)
target_link_libraries(reflex-ethercat-check PRIVATE reflex_ethercat_master reflex_cli)
