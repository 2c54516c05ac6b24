add_library(argraph_core INTERFACE)
add_library(argraph::core ALIAS argraph_core)
target_include_directories(argraph_core INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
