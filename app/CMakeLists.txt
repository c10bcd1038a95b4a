# The monitor page is embedded in the binary (app/monitor/page.html -> monitor_page.hpp).
set(SILOFLOW_PAGE_FILE ${CMAKE_CURRENT_SOURCE_DIR}/monitor/page.html)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${SILOFLOW_PAGE_FILE})
if(EXISTS ${SILOFLOW_PAGE_FILE})
  file(READ ${SILOFLOW_PAGE_FILE} SILOFLOW_MONITOR_PAGE)
else()
  set(SILOFLOW_MONITOR_PAGE "<!doctype html><title>siloflow</title><p>page.html missing from this build</p>")
endif()
configure_file(monitor_page.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/monitor_page.hpp @ONLY)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# The study presets (studies/*.toml) are embedded too, like the sim presets.
file(GLOB SILOFLOW_STUDY_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/studies/*.toml)
set(SILOFLOW_STUDIES_HPP ${CMAKE_CURRENT_BINARY_DIR}/siloflow_study_presets.hpp)
add_custom_command(
  OUTPUT ${SILOFLOW_STUDIES_HPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${SILOFLOW_STUDIES_HPP} -DDIR=${PROJECT_SOURCE_DIR}/studies -DNS=siloflow::app
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_presets.cmake
  DEPENDS ${SILOFLOW_STUDY_FILES} ${PROJECT_SOURCE_DIR}/cmake/embed_presets.cmake
  COMMENT "Embedding study presets")

add_executable(siloflow main.cpp cmd_sim.cpp cmd_bench.cpp cmd_collect.cpp cmd_replay.cpp cmd_import_dump.cpp cmd_analyze.cpp analyze_config.cpp
               cmd_study.cpp study_spec.cpp cmd_monitor.cpp monitor.cpp ${SILOFLOW_STUDIES_HPP})
target_include_directories(siloflow PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(siloflow PRIVATE siloflow_sim siloflow_collector siloflow_analyzer siloflow_proto_zmq CLI11::CLI11 spdlog::spdlog
                      nlohmann_json::nlohmann_json PkgConfig::HTTPLIB tomlplusplus::tomlplusplus)
target_compile_definitions(siloflow PRIVATE SILOFLOW_VERSION="${PROJECT_VERSION}")
set_target_properties(siloflow PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
