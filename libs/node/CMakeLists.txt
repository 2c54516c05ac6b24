find_package(spdlog CONFIG REQUIRED)
find_package(fmt CONFIG REQUIRED)
argraph_library(node
  SOURCES src/params.cpp src/names.cpp src/command_line.cpp src/shutdown.cpp
          src/message.cpp src/node.cpp src/reflect.cpp src/start.cpp src/qos.cpp
  PUBLIC_LIBS argraph::bus argraph::msgs argraph::core spdlog::spdlog fmt::fmt
  PRIVATE_LIBS Threads::Threads)
