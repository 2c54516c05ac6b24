argraph_executable(bag_recorder SOURCES main.cpp LIBS argraph::node argraph::bag)
