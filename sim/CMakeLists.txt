# Embed presets/*.toml into the library so `--preset NAME` works from anywhere.
file(GLOB SILOFLOW_PRESET_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/presets/*.toml)
set(SILOFLOW_PRESETS_HPP ${CMAKE_CURRENT_BINARY_DIR}/generated/siloflow_presets.hpp)
add_custom_command(
  OUTPUT ${SILOFLOW_PRESETS_HPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${SILOFLOW_PRESETS_HPP} -DDIR=${PROJECT_SOURCE_DIR}/presets
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_presets.cmake
  DEPENDS ${SILOFLOW_PRESET_FILES} ${PROJECT_SOURCE_DIR}/cmake/embed_presets.cmake
  COMMENT "Embedding presets")

add_library(siloflow_sim
  src/particles.cpp
  src/huge_pages.cpp
  src/damping.cpp
  src/laws.cpp
  src/spec.cpp
  src/neighbor_list.cpp
  src/morton.cpp
  src/simulation.cpp
  src/fill.cpp
  src/deposit.cpp
  src/driver.cpp
  src/state_io.cpp
  src/init_check.cpp
  src/state_csv.cpp
  src/checkpoint_io.cpp
  src/vtk.cpp
  src/bench.cpp
  src/contact_batch.cpp
  ${SILOFLOW_PRESETS_HPP})
# the SIMD contact kernel: Highway (headers only) compiles it per instruction set (it
# includes itself as "src/contact_batch.cpp"); no fused multiply-add, so each lane is the
# scalar law bit for bit
set_source_files_properties(src/contact_batch.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
target_include_directories(siloflow_sim PUBLIC include PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(siloflow_sim
  PUBLIC siloflow_common OpenMP::OpenMP_CXX spdlog::spdlog siloflow_proto
  PRIVATE tomlplusplus::tomlplusplus ${HDF5_C_LIBRARIES} nlohmann_json::nlohmann_json)
target_include_directories(siloflow_sim PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(siloflow_sim PRIVATE SILOFLOW_VERSION="${PROJECT_VERSION}")
