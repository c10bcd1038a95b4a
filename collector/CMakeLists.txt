# collector: online averaging and HDF5 recording (library siloflow_collector).
file(GLOB SILOFLOW_COLLECTOR_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(siloflow_collector ${SILOFLOW_COLLECTOR_SOURCES})
target_include_directories(siloflow_collector PUBLIC include PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(siloflow_collector PUBLIC siloflow_common siloflow_proto siloflow_proto_zmq tomlplusplus::tomlplusplus PRIVATE ${HDF5_C_LIBRARIES} nlohmann_json::nlohmann_json ZLIB::ZLIB)
