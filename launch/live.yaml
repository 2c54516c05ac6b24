# The live pipeline: a camera (Aravis GigE Vision / USB3 Vision, libcamera, or any source of
# camera_grabber) -> tracker (black-square markers -> /tf) -> occlusion_renderer, with the
# virtual objects of a scene file (scenario publishes them on /scene/objects).
#
#   camera_grabber --/camera/left/image + calibration--> tracker --/tf, /markers-->
#   occlusion_renderer --/render/composite, /render/key  (scenario --/scene/objects-->)
#
# Without a camera, Aravis's fake GigE Vision camera stands in (the default source):
#   arv-fake-gv-camera-0.8 -i 127.0.0.1 &
#   argraph launch launch/live.yaml [scene:=launch/live/floating_cubes.yaml]
# A real camera: source:=aravis:DEVICE_ID (camera_grabber --list) calibration:=FILE
# markers:=MARKER_SCENE. Recording: launch/live_record.yaml (this graph plus a bag_recorder).
# The graph stops when the camera node ends (frames:=N, or a fatal camera error).
graph: $(env ARGRAPH_GRAPH live)
args:
  source: {default: "aravis:Aravis-Fake-GV01", doc: "camera source: aravis:ID, libcamera:N|ID, files:GLOB, video:FILE, synthetic:room"}
  calibration: {default: $(dirname)/live/aravis_fake_gv.yaml, doc: "camera calibration file (argraph.camera/1 or ROS camera_info); default: the fake camera's nominal one"}
  frames: {default: 0, doc: "stop after this many frames (0: until stopped)"}
  rate: {default: 0, doc: "acquisition frame rate, Hz (0: the camera's)"}
  pixel_format: {default: "", doc: "GenICam PixelFormat to request (empty: the camera's)"}
  exposure_us: {default: -1, doc: "exposure, microseconds (<0: the camera's)"}
  gain_db: {default: -1, doc: "analog gain, dB (<0: the camera's)"}
  markers: {default: $(dirname)/live/markers.yaml, doc: "tracker marker scene file (default: one 10 cm ArUco marker 0 at the world origin)"}
  scene: {default: $(dirname)/live/no_objects.yaml, doc: "scene file (argraph.scene/1) with the virtual objects"}
  mode: {default: model, doc: "occlusion mode: none, model, zbuffer, mesh, mixed (no depth live: model)"}
  tracker_exec: {default: tracker, doc: "executable of the tracking node"}
  renderer_exec: {default: occlusion_renderer, doc: "executable of the rendering node"}
nodes:
  - name: tracker
    exec: $(arg tracker_exec)
    params:
      markers: $(arg markers)
  - name: scenario
    exec: scenario
    params:
      scene: $(arg scene)
      image_in: ""
  - name: renderer
    exec: $(arg renderer_exec)
    params:
      mode: $(arg mode)
  - name: camera
    exec: camera_grabber
    required: true
    params:
      source: $(arg source)
      calibration: $(arg calibration)
      frames: $(arg frames)
      frame_rate_hz: $(arg rate)
      pixel_format: $(arg pixel_format)
      exposure_us: $(arg exposure_us)
      gain_db: $(arg gain_db)
