argraph_executable(bag_player SOURCES main.cpp LIBS argraph::node argraph::bag)
