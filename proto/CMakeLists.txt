# proto: the wire format. Depends on nothing else of siloflow's.
add_library(siloflow_proto src/codec.cpp src/messages.cpp src/field_update.cpp src/sink.cpp src/run_stream.cpp)
target_include_directories(siloflow_proto PUBLIC include)
target_link_libraries(siloflow_proto PRIVATE PkgConfig::XXHASH PkgConfig::SODIUM nlohmann_json::nlohmann_json)
# The ZeroMQ transport of the format: send/receive, endpoint rules, the stream sinks.
add_library(siloflow_proto_zmq src/zmq_io.cpp src/stream_sink.cpp)
target_include_directories(siloflow_proto_zmq PUBLIC include)
target_link_libraries(siloflow_proto_zmq PUBLIC siloflow_proto PkgConfig::ZMQ spdlog::spdlog)
