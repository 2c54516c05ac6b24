argraph_test(test_camera_fake_gv SOURCES test_fake_gv.cpp LIBS argraph::camera
  LABELS integration RUN_SERIAL TIMEOUT 240)
