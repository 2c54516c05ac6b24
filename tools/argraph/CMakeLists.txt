# One executable; each sub-command is a cmd_*.cpp file that registers itself. The libraries
# a command needs are linked when their targets exist (so partial builds still link).
file(GLOB cmd_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(argraph main.cpp ${cmd_sources})
target_include_directories(argraph PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
foreach(lib core msgs bus node launch bag)
  if(TARGET argraph::${lib})
    target_link_libraries(argraph PRIVATE argraph::${lib})
  endif()
endforeach()
find_package(CLI11 CONFIG REQUIRED)
target_link_libraries(argraph PRIVATE CLI11::CLI11)
