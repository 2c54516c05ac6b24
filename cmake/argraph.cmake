# Helpers shared by every folder of the tree.
include(GoogleTest)

# Adds each sub-folder of DIR that has a CMakeLists.txt and is selected by
# ARGRAPH_COMPONENTS (all, or a list of folder names).
function(argraph_add_components dir)
  file(GLOB children RELATIVE ${CMAKE_SOURCE_DIR}/${dir} ${CMAKE_SOURCE_DIR}/${dir}/*)
  list(SORT children)
  foreach(child IN LISTS children)
    if(EXISTS ${CMAKE_SOURCE_DIR}/${dir}/${child}/CMakeLists.txt)
      if(ARGRAPH_COMPONENTS STREQUAL "all" OR child IN_LIST ARGRAPH_COMPONENTS)
        add_subdirectory(${dir}/${child})
      endif()
    endif()
  endforeach()
endfunction()

# argraph_library(NAME SOURCES ... [PUBLIC_LIBS ...] [PRIVATE_LIBS ...])
# One target argraph_<NAME> with alias argraph::<NAME>; include/ is PUBLIC, src/ PRIVATE.
function(argraph_library name)
  cmake_parse_arguments(A "" "" "SOURCES;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  add_library(argraph_${name} STATIC ${A_SOURCES})
  add_library(argraph::${name} ALIAS argraph_${name})
  target_include_directories(argraph_${name}
    PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(argraph_${name} PUBLIC ${A_PUBLIC_LIBS} PRIVATE ${A_PRIVATE_LIBS})
endfunction()

# argraph_executable(NAME SOURCES ... [LIBS ...]): an executable landing in build/bin/.
function(argraph_executable name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_LIBS})
endfunction()

# argraph_test(NAME SOURCES ... [LIBS ...] [LABELS ...] [TIMEOUT s] [RUN_SERIAL])
# A GoogleTest executable whose tests are discovered one by one for ctest. Tests see
# ARGRAPH_BIN_DIR (build/bin), ARGRAPH_SOURCE_DIR and ARGRAPH_VENV_PYTHON in their
# environment.
function(argraph_test name)
  cmake_parse_arguments(A "RUN_SERIAL" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT 300)
  endif()
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_LIBS} GTest::gtest GTest::gtest_main GTest::gmock)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    ARGRAPH_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
    ARGRAPH_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    ARGRAPH_BUILD_DIR="${CMAKE_BINARY_DIR}"
    ARGRAPH_VENV_PYTHON="${CMAKE_BINARY_DIR}/venv/bin/python")
  set(props TIMEOUT ${A_TIMEOUT} LABELS "${A_LABELS}")
  if(A_RUN_SERIAL)
    list(APPEND props RUN_SERIAL TRUE)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${props})
endfunction()
