# common: what every stage shares and nothing of ours (library siloflow_common): the
# HDF5 helpers, the configuration key table, atomic file replacement.
add_library(siloflow_common src/atomic_file.cpp)
target_include_directories(siloflow_common PUBLIC include ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(siloflow_common PUBLIC tomlplusplus::tomlplusplus ${HDF5_C_LIBRARIES})
