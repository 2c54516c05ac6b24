argraph_test(test_camera_fake_gv SOURCES test_fake_gv.cpp LIBS argraph::camera
  LABELS integration RUN_SERIAL TIMEOUT 240)
if(TARGET argraph::node AND TARGET camera_grabber)
  argraph_test(test_camera_grabber SOURCES test_camera_grabber.cpp
    LIBS argraph::node argraph::convert argraph::scene LABELS integration RUN_SERIAL TIMEOUT 300)
  add_dependencies(test_camera_grabber camera_grabber)
endif()
