argraph_executable(camera_grabber SOURCES main.cpp frame_publisher.cpp
  LIBS argraph::camera argraph::node argraph::convert argraph::scene)
