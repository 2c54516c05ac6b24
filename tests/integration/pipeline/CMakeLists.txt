# Whole-pipeline process tests: the launch files of launch/ (live.yaml with the fake GigE
# camera, demo.yaml's lockstep replay, experiments/) run by `argraph launch`.
set(_pipeline_nodes argraph camera_grabber tracker scenario occlusion_renderer stereo_depth
    placement_solver image_writer bag_player bag_recorder)
set(_have_all TRUE)
foreach(t IN LISTS _pipeline_nodes)
  if(NOT TARGET ${t})
    set(_have_all FALSE)
  endif()
endforeach()

if(_have_all AND TARGET argraph::node AND TARGET argraph::convert)
  # RUN_SERIAL: the fake GigE camera listens on 127.0.0.1's GVCP port, as in tests/integration/camera.
  argraph_test(test_live_pipeline SOURCES test_live_pipeline.cpp
    LIBS argraph::node argraph::convert argraph::core LABELS integration RUN_SERIAL TIMEOUT 300)
  add_dependencies(test_live_pipeline ${_pipeline_nodes})
endif()

if(_have_all AND TARGET truth_depth AND TARGET argraph::node AND TARGET argraph::scene)
  argraph_test(test_lockstep_replay SOURCES test_lockstep_replay.cpp
    LIBS argraph::node argraph::scene argraph::core argraph::bag_mcap argraph::convert
    LABELS integration TIMEOUT 900)
  add_dependencies(test_lockstep_replay ${_pipeline_nodes} truth_depth)
endif()
