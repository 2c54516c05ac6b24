# The live stereo pipeline: two cameras (two camera_grabber instances, one per side) ->
# stereo_depth -> scenario + placement_solver (virtual objects dropped onto the live depth) ->
# occlusion_renderer (Z-buffer occlusion by the live depth map).
#
#   camera_left, camera_right --/camera/{left,right}/image + calibration--> stereo_depth
#   --/stereo/depth, /stereo/calibration--> scenario --/placement/request--> placement_solver
#   --/tf--> occlusion_renderer (left images) --/render/composite, /render/key
#
# Without cameras, two of Aravis's fake GigE Vision cameras stand in (the default sources):
#   arv-fake-gv-camera-0.8 -i 127.0.0.1 -s GV01 & arv-fake-gv-camera-0.8 -i 127.0.0.1 -s GV02 &
#   argraph launch launch/live_stereo.yaml
# A real rig: left:=aravis:ID right:=aravis:ID calibration_left:=L.yaml calibration_right:=R.yaml
# (from `calibrator stereo`, with the rectification R and P). Free-running cameras are paired
# by capture stamp within stamp_tolerance_ms (half a frame period by default); a triggered
# rig (trigger:=Line1 on both) can use 1 ms.
# The renderer composites onto stereo_depth's rectified left image (/stereo/left/image_rect,
# the depth map's own pixels, with /stereo/calibration) and waits up to input_wait_ms for the
# depth map of each image's stamp. Without any camera, Aravis's in-process fake camera serves
# both sides (each grabber has its own): left:=aravis:Fake_1 right:=aravis:Fake_1.
graph: $(env ARGRAPH_GRAPH live_stereo)
args:
  left: {default: "aravis:Aravis-Fake-GV01", doc: "left camera source"}
  right: {default: "aravis:Aravis-Fake-GV02", doc: "right camera source"}
  calibration_left: {default: $(dirname)/live/aravis_fake_gv.yaml, doc: "left calibration file (empty: the source's own)"}
  calibration_right: {default: $(dirname)/live/aravis_fake_gv_right.yaml, doc: "right calibration file (empty: the source's own)"}
  frames: {default: 0, doc: "stop after this many frames (0: until stopped)"}
  rate: {default: 0, doc: "acquisition frame rate, Hz (0: the camera's)"}
  trigger: {default: "off", doc: "off, software, or a trigger line (Line1) on both cameras"}
  stamp_tolerance_ms: {default: 20, doc: "largest left/right capture-stamp gap of a pair"}
  num_disparities: {default: 64, doc: "disparities searched by stereo_depth (multiple of 16)"}
  scene: {default: $(dirname)/live/no_objects.yaml, doc: "scene file (argraph.scene/1) with the virtual objects to drop"}
  mode: {default: zbuffer, doc: "occlusion mode: none, model, zbuffer, mesh, mixed"}
  depth_exec: {default: stereo_depth, doc: "executable of the depth node"}
nodes:
  - name: depth
    exec: $(arg depth_exec)
    params:
      num_disparities: $(arg num_disparities)
      stamp_tolerance_ms: $(arg stamp_tolerance_ms)
  - name: scenario
    exec: scenario
    params:
      scene: $(arg scene)
      image_in: ""
  - name: placement
    exec: placement_solver
  - name: renderer
    exec: occlusion_renderer
    params:
      mode: $(arg mode)
      input_wait_ms: 200
    remaps:
      /camera/left/image: /stereo/left/image_rect
      /camera/left/calibration: /stereo/calibration
  - name: camera_right
    exec: camera_grabber
    params:
      source: $(arg right)
      calibration: $(arg calibration_right)
      frame_id: camera_right
      frames: $(arg frames)
      frame_rate_hz: $(arg rate)
      trigger: $(arg trigger)
    remaps:
      /camera/left/image: /camera/right/image
      /camera/left/calibration: /camera/right/calibration
  - name: camera_left
    exec: camera_grabber
    required: true
    params:
      source: $(arg left)
      calibration: $(arg calibration_left)
      frames: $(arg frames)
      frame_rate_hz: $(arg rate)
      trigger: $(arg trigger)
