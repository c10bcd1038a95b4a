# study: the study supervisor and the monitor (library siloflow_study): what `siloflow study`
# and `siloflow monitor` run, over every stage's library; app/ only parses their options.
# The monitor page is embedded (study/monitor/page.html -> monitor_page.hpp).
set(SILOFLOW_PAGE_FILE ${CMAKE_CURRENT_SOURCE_DIR}/monitor/page.html)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${SILOFLOW_PAGE_FILE})
if(EXISTS ${SILOFLOW_PAGE_FILE})
  file(READ ${SILOFLOW_PAGE_FILE} SILOFLOW_MONITOR_PAGE)
else()
  set(SILOFLOW_MONITOR_PAGE "<!doctype html><title>siloflow</title><p>page.html missing from this build</p>")
endif()
configure_file(src/monitor_page.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/monitor_page.hpp @ONLY)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# The study presets (studies/*.toml) are embedded too, like the sim presets.
file(GLOB SILOFLOW_STUDY_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/studies/*.toml)
set(SILOFLOW_STUDIES_HPP ${CMAKE_CURRENT_BINARY_DIR}/siloflow_study_presets.hpp)
add_custom_command(
  OUTPUT ${SILOFLOW_STUDIES_HPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${SILOFLOW_STUDIES_HPP} -DDIR=${PROJECT_SOURCE_DIR}/studies -DNS=siloflow::study
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_presets.cmake
  DEPENDS ${SILOFLOW_STUDY_FILES} ${PROJECT_SOURCE_DIR}/cmake/embed_presets.cmake
  COMMENT "Embedding study presets")

file(GLOB SILOFLOW_STUDY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(siloflow_study ${SILOFLOW_STUDY_SOURCES} ${SILOFLOW_STUDIES_HPP})
target_include_directories(siloflow_study PUBLIC include PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(siloflow_study PUBLIC siloflow_common siloflow_sim siloflow_collector siloflow_analyzer
                      siloflow_proto_zmq nlohmann_json::nlohmann_json
                      PRIVATE spdlog::spdlog PkgConfig::HTTPLIB tomlplusplus::tomlplusplus)
