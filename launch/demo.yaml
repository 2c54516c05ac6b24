# The default pipeline (make demo): a recorded stereo session replayed in lockstep through
# stereo depth, automatic placement and occlusion rendering; every output picture is written
# to a folder and every topic recorded into OUT/session.mcap.
#
#   bag_player --/camera/{left,right}/image + calibration--> stereo_depth --/stereo/depth-->
#   scenario (scene objects, drop requests) --/placement/request--> placement_solver
#   --/tf, /placement/result--> scenario (frame barrier on /stereo/left/image_rect)
#   --/scenario/image--> occlusion_renderer (camera: /stereo/calibration)
#   --/render/composite, /render/key--> image_writer
#   bag_player --/camera/left/image--> tracker (ArUco markers of markers:=FILE) --/tf
#   (T_world_camera)--> placement_solver (collision:=model) and occlusion_renderer (mode:=model)
#
# Swap a node by editing its exec: line or with stereo_exec:=... (same topics).
graph: $(env ARGRAPH_GRAPH demo)
args:
  session: {doc: "recorded MCAP session to replay"}
  scene: {doc: "scene file (argraph.scene/1) with the virtual objects to drop"}
  out: {doc: "folder for the output pictures"}
  mode: {default: zbuffer, doc: "occlusion mode: none, model, zbuffer, mesh, mixed"}
  stereo_exec: {default: stereo_depth, doc: "executable of the depth node"}
  num_disparities: {default: 128, doc: "disparities searched by stereo_depth"}
  markers: {default: $(dirname)/scenes/synthetic_markers.yaml, doc: "the tracker's targets (ArUco markers, boards, chessboards; default: the synthetic room's markers)"}
  collision: {default: depth, doc: "what dropped objects hit: depth, model (the scene's real objects), mixed"}
  tracker_image: {default: /camera/left/image, doc: "the tracker's images (/stereo/left/image_rect: track in the rectified frame the composites are drawn in)"}
  tracker_calibration: {default: /camera/left/calibration, doc: "the tracker's calibration topic (/stereo/calibration with the rectified image)"}
  wait_for: {default: "[/stereo/mesh]", doc: "topics the scenario's frame barrier also waits for (\"[]\" for a depth node without a mesh)"}
nodes:
  - name: session_recorder
    exec: bag_recorder
    env: {ARGRAPH_LOCKSTEP: "1"}
    params:
      output: $(arg out)/session.mcap
      compression: lz4
  - name: depth
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: $(arg stereo_exec)
    params:
      num_disparities: $(arg num_disparities)
  - name: scenario
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: scenario
    params:
      scene: $(arg scene)
      wait_for: $(arg wait_for)
      # The rectified left image (the depth map's pixels: the same image for a pair that
      # was already rectified) is what the renderer composites onto.
      image_in: /stereo/left/image_rect
  - name: tracker
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: tracker
    params:
      markers: $(arg markers)
      image: $(arg tracker_image)
      calibration_topic: $(arg tracker_calibration)
  - name: placement
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: placement_solver
    params:
      collision: $(arg collision)
  - name: renderer
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: occlusion_renderer
    params:
      mode: $(arg mode)
      publish_mask: true
    remaps:
      /camera/left/image: /scenario/image
      /camera/left/calibration: /stereo/calibration
  - name: writer
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: image_writer
    params:
      topics: [/render/composite, /render/key, /render/mask, /stereo/depth]
      out_dir: $(arg out)
  - name: player
    exec: bag_player
    required: true
    params:
      file: $(arg session)
      lockstep: true
      wait_for_subscribers_s: 30
      wait_for_nodes: [/session_recorder, /depth, /tracker, /scenario, /placement, /renderer, /writer]
      lockstep_timeout_s: 120
