add_executable(siloflow main.cpp cmd_sim.cpp cmd_bench.cpp cmd_collect.cpp cmd_replay.cpp cmd_import_dump.cpp cmd_analyze.cpp cmd_study.cpp)
target_link_libraries(siloflow PRIVATE siloflow_sim siloflow_collector siloflow_analyzer siloflow_proto_zmq CLI11::CLI11 spdlog::spdlog
                      nlohmann_json::nlohmann_json)
target_compile_definitions(siloflow PRIVATE SILOFLOW_VERSION="${PROJECT_VERSION}")
set_target_properties(siloflow PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
