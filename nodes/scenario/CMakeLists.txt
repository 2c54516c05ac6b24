argraph_executable(scenario SOURCES main.cpp LIBS argraph::node argraph::scene argraph::convert)
