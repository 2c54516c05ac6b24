# bench_pipeline's graph: the stereo pipeline free-running (no lockstep) at 640x480:
#   camera_grabber (synthetic:room, left/right/true depth at `rate`) -> stereo_depth ->
#   scenario (drops the cubes of room_drop.yaml on every depth map; frame barrier) ->
#   placement_solver -> scenario -> occlusion_renderer (Z-buffer) -> /render/composite
graph: $(env ARGRAPH_GRAPH bench_pipeline)
args:
  rate: {default: 30, doc: "camera frame rate, Hz"}
  num_disparities: {default: 64, doc: "disparities searched by stereo_depth"}
  downscale: {default: 1, doc: "stereo_depth matches at 1/downscale resolution"}
  mode: {default: zbuffer, doc: "occlusion mode"}
  publish_mesh: {default: false, doc: "stereo_depth also tessellates /stereo/mesh"}
  scene: {default: $(dirname)/room_drop.yaml, doc: "scene with the cubes to drop"}
nodes:
  - name: depth
    exec: stereo_depth
    params:
      num_disparities: $(arg num_disparities)
      downscale: $(arg downscale)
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
  - name: camera
    exec: camera_grabber
    required: true
    params:
      source: synthetic:room
      frame_rate_hz: $(arg rate)
      wait_for_subscribers_s: 0
