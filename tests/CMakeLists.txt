include(GoogleTest)
# Unit tests (label `unit`, CI): one part or one formula at a time, in this process
file(GLOB SILOFLOW_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sim/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/proto/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/collector/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/analyzer/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/study/*.cpp)
add_executable(siloflow_tests ${SILOFLOW_TEST_SOURCES})
# ... integration tests (label `integration`, CI): real `siloflow` processes over ZeroMQ and HDF5
file(GLOB SILOFLOW_INTEGRATION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/*.cpp)
add_executable(siloflow_integration_tests ${SILOFLOW_INTEGRATION_SOURCES})
# ... and long physics validations (label `long`, not run by CI): tests/long/*.cpp
file(GLOB SILOFLOW_LONG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/long/*.cpp)
set(targets siloflow_tests siloflow_integration_tests)
if(SILOFLOW_LONG_SOURCES)
  add_executable(siloflow_long_tests ${SILOFLOW_LONG_SOURCES})
  list(APPEND targets siloflow_long_tests)
endif()
foreach(t ${targets})
  target_link_libraries(${t} PRIVATE siloflow_study siloflow_sim siloflow_collector siloflow_analyzer siloflow_proto GTest::gtest_main ${HDF5_C_LIBRARIES} ZLIB::ZLIB)
  target_include_directories(${t} PRIVATE ${HDF5_C_INCLUDE_DIRS} ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${t} PRIVATE SILOFLOW_BINARY="$<TARGET_FILE:siloflow>" SILOFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(${t} siloflow)
endforeach()
# passive OpenMP waiting: ctest -j2 runs 2-thread tests side by side on 2 cores
gtest_discover_tests(siloflow_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit ENVIRONMENT OMP_WAIT_POLICY=passive)
gtest_discover_tests(siloflow_integration_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS integration ENVIRONMENT OMP_WAIT_POLICY=passive)
if(SILOFLOW_LONG_SOURCES)
  gtest_discover_tests(siloflow_long_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS long TIMEOUT 3600 ENVIRONMENT OMP_WAIT_POLICY=passive)
endif()
# libFuzzer targets for the wire decoder and the dump reader (clang only): cmake -DSILOFLOW_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++
if(SILOFLOW_FUZZ)
  add_executable(fuzz_decode fuzz/fuzz_decode.cpp)
  target_compile_options(fuzz_decode PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_decode PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_decode PRIVATE siloflow_proto)
  add_executable(fuzz_dump fuzz/fuzz_dump.cpp)
  target_compile_options(fuzz_dump PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_dump PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_dump PRIVATE siloflow_collector)
  add_executable(fuzz_make_seeds fuzz/make_seeds.cpp)
  target_link_libraries(fuzz_make_seeds PRIVATE siloflow_proto)
endif()
# Real-process checks outside GoogleTest: the deploy scripts (bash, systemd units, the
# Slurm scripts run here on loopback) and the monitor page in headless Chromium.
include(${CMAKE_CURRENT_SOURCE_DIR}/deploy/deploy_tests.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/web/web_tests.cmake OPTIONAL)
# The C++ sources follow .clang-format (skipped where clang-format is missing).
add_test(NAME Format.SourcesFollowClangFormat COMMAND ${PROJECT_SOURCE_DIR}/scripts/check_format.sh)
set_tests_properties(Format.SourcesFollowClangFormat PROPERTIES LABELS unit SKIP_RETURN_CODE 77)
# bench/liggghts/state2data.py and in.large with real LIGGGHTS: the data file holds the
# state's grains as LIGGGHTS reads them (skipped where LIGGGHTS is missing).
add_test(NAME Bench.LiggghtsReadsTheStatesGrainsFromState2data
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/bench/test_state2data.py $<TARGET_FILE:siloflow>
                 ${CMAKE_CURRENT_BINARY_DIR}/state2data)
set_tests_properties(Bench.LiggghtsReadsTheStatesGrainsFromState2data PROPERTIES LABELS integration SKIP_RETURN_CODE 77 TIMEOUT 300)
