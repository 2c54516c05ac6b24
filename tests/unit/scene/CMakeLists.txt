argraph_test(test_scene SOURCES test_camera_model.cpp test_pose_pfm.cpp LIBS argraph::scene LABELS unit)
