# analyzer: a_eff, lambda, k2, the scaling collapse and the flow-rate laws (library siloflow_analyzer).
find_package(Eigen3 REQUIRED NO_MODULE)
file(GLOB SILOFLOW_ANALYZER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(siloflow_analyzer ${SILOFLOW_ANALYZER_SOURCES})
target_include_directories(siloflow_analyzer PUBLIC include)
target_link_libraries(siloflow_analyzer PUBLIC siloflow_common siloflow_proto siloflow_proto_zmq nlohmann_json::nlohmann_json Eigen3::Eigen
                      PRIVATE tomlplusplus::tomlplusplus spdlog::spdlog)
# The plot script travels with the binary: build/share/siloflow/siloflow_plots.py
configure_file(plots/siloflow_plots.py ${PROJECT_BINARY_DIR}/share/siloflow/siloflow_plots.py COPYONLY)
target_compile_definitions(siloflow_analyzer PRIVATE SILOFLOW_PLOT_SCRIPT_SOURCE="${CMAKE_CURRENT_SOURCE_DIR}/plots/siloflow_plots.py")
