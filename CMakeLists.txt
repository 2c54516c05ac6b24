cmake_minimum_required(VERSION 3.25)
project(argraph VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
add_compile_options(-Wall -Wextra)

# ARGRAPH_COMPONENTS limits the build to some folders of libs/, nodes/, tools/, tests/*/
# and bench/ (by folder name), for working on one part; "all" builds everything.
set(ARGRAPH_COMPONENTS "all" CACHE STRING "Folders to build (semicolon list) or all")
option(ARGRAPH_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
if(ARGRAPH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

include(cmake/argraph.cmake)

find_package(Threads REQUIRED)
find_package(GTest REQUIRED)
enable_testing()

add_subdirectory(msgs)
argraph_add_components(libs)
argraph_add_components(nodes)
argraph_add_components(tools)
argraph_add_components(tests/unit)
argraph_add_components(tests/integration)
argraph_add_components(bench)
