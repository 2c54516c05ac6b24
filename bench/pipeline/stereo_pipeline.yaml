# bench_pipeline's graph: the stereo pipeline free-running (no lockstep) at 640x480:
#   camera_grabber (synthetic:room, left/right/true depth at `rate`; or, with replay:=true,
#   bag_player replaying a recorded synthetic:room session in real time at rate_scale x its
#   recorded rate, as camera hardware would deliver it: no rendering on the CPU) -> stereo_depth ->
#   scenario (drops the cubes of room_drop.yaml on every depth map; frame barrier) ->
#   placement_solver -> scenario -> occlusion_renderer (Z-buffer) -> /render/composite
graph: $(env ARGRAPH_GRAPH bench_pipeline)
args:
  rate: {default: 30, doc: "camera frame rate, Hz"}
  num_disparities: {default: 64, doc: "disparities searched by stereo_depth"}
  downscale: {default: 1, doc: "stereo_depth matches at 1/downscale resolution"}
  matcher: {default: census, doc: "stereo_depth's raw matcher: census (its default) or sgbm"}
  census_threads: {default: $(env ARGRAPH_CENSUS_THREADS 0), doc: "stereo_depth's census threads (0: auto; env ARGRAPH_CENSUS_THREADS)"}
  mode: {default: zbuffer, doc: "occlusion mode"}
  publish_mesh: {default: false, doc: "stereo_depth also tessellates /stereo/mesh"}
  scene: {default: $(dirname)/room_drop.yaml, doc: "scene with the cubes to drop"}
  camera: {default: true, doc: "run the synthetic camera (false with replay:=true)"}
  replay: {default: false, doc: "replay session instead of the camera"}
  session: {default: "", doc: "recorded session (launch/record.yaml) for replay:=true"}
  rate_scale: {default: 1, doc: "replay speed over the recorded rate"}
nodes:
  - name: depth
    exec: stereo_depth
    params:
      num_disparities: $(arg num_disparities)
      downscale: $(arg downscale)
      matcher: $(arg matcher)
      census_threads: $(arg census_threads)
      publish_mesh: $(arg publish_mesh)
  - name: scenario
    exec: scenario
    params:
      scene: $(arg scene)
  - name: placement
    exec: placement_solver
  - name: renderer
    exec: occlusion_renderer
    params:
      mode: $(arg mode)
      publish_key: false
    remaps:
      /camera/left/image: /scenario/image
  - name: player
    exec: bag_player
    if: $(arg replay)
    required: true
    params:
      file: $(arg session)
      rate: $(arg rate_scale)
      topics: [/camera/left/image, /camera/right/image, /camera/left/calibration,
               /camera/right/calibration]
      wait_for_subscribers_s: 30
      wait_for_nodes: [/depth, /scenario, /placement, /renderer]
  - name: camera
    exec: camera_grabber
    if: $(arg camera)
    required: true
    params:
      source: synthetic:room
      frame_rate_hz: $(arg rate)
      wait_for_subscribers_s: 0
