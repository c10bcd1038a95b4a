# app: the `siloflow` binary, one file per subcommand; each parses its options and calls
# the stages' libraries (the study supervisor and the monitor are study/).
add_executable(siloflow main.cpp cmd_sim.cpp cmd_bench.cpp cmd_collect.cpp cmd_keygen.cpp cmd_replay.cpp
               cmd_import_dump.cpp cmd_analyze.cpp cmd_study.cpp cmd_monitor.cpp)
target_link_libraries(siloflow PRIVATE siloflow_study siloflow_sim siloflow_collector siloflow_analyzer siloflow_proto_zmq
                      CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
target_compile_definitions(siloflow PRIVATE SILOFLOW_VERSION="${PROJECT_VERSION}")
set_target_properties(siloflow PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
