argraph_executable(relay SOURCES main.cpp LIBS argraph::node)
