# Experiment: launch/demo.yaml's pipeline with stereo_depth swapped for the session's true
# depth (one line: the depth node's exec), so that placement and occlusion are judged apart
# from stereo errors. Needs a session recorded from a synthetic source (it carries
# /truth/depth), e.g.
#   argraph launch launch/record.yaml source:=synthetic:room frames:=12 output:=room.mcap
#   argraph launch launch/experiments/gt_depth.yaml session:=room.mcap \
#     scene:=launch/scenes/synthetic_room.yaml out:=out/gt_depth mode:=zbuffer
#
#   bag_player --/truth/depth, /camera/left/calibration--> truth_depth --/stereo/depth,
#   /stereo/calibration--> scenario --/placement/request--> placement_solver --/tf,
#   /placement/result--> scenario (frame barrier) --/scenario/image--> occlusion_renderer
#   --/render/composite, /render/key, /render/mask--> image_writer
#
# truth_depth publishes no /stereo/mesh: occlusion modes none, model and zbuffer.
graph: $(env ARGRAPH_GRAPH gt_depth)
args:
  session: {doc: "recorded MCAP session of a synthetic source (with /truth/depth)"}
  scene: {doc: "scene file (argraph.scene/1) with the virtual objects to drop"}
  out: {doc: "folder for the output pictures"}
  mode: {default: zbuffer, doc: "occlusion mode: none, model, zbuffer"}
  depth_exec: {default: truth_depth, doc: "executable of the depth node (stereo_depth: the demo)"}
nodes:
  - name: session_recorder
    exec: bag_recorder
    env: {ARGRAPH_LOCKSTEP: "1"}
    params:
      output: $(arg out)/session.mcap
      compression: lz4
  - name: depth
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: $(arg depth_exec)
  - name: scenario
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: scenario
    params:
      scene: $(arg scene)
  - name: placement
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: placement_solver
  - name: renderer
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: occlusion_renderer
    params:
      mode: $(arg mode)
      publish_mask: true
    remaps:
      /camera/left/image: /scenario/image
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
      wait_for_nodes: [/session_recorder, /depth, /scenario, /placement, /renderer, /writer]
      lockstep_timeout_s: 120
