# The demo's processing graph (launch/demo.yaml) without its player and recorder, every node
# acking in lockstep: the test starts it, waits until every node reports on /argraph/status
# (so all subscriptions exist), then plays the session with `argraph bag play --lockstep`.
#
# image_delay (a relay) holds each released image for image_delay_ms before the renderer gets
# it: a workaround for a race in the node executor (libs/node spin_once drains subscriptions in
# the order they were made, not in publish order): when the renderer wakes with /tf (the poses
# placement_solver just published) and /scenario/image both pending, it draws the image first,
# with the previous poses. renderer_image:=/scenario/image runs without the workaround.
graph: $(env ARGRAPH_GRAPH lockstep_pipeline)
args:
  scene: {doc: "scene file with the virtual objects to drop"}
  out: {doc: "folder for the written images"}
  mode: {default: zbuffer, doc: "occlusion mode"}
  depth_exec: {default: stereo_depth, doc: "stereo_depth or truth_depth"}
  renderer_image: {default: /scenario/image_delayed, doc: "the renderer's image topic"}
  image_delay_ms: {default: 200, doc: "how long image_delay holds each image"}
  wait_for: {default: "[/stereo/mesh]", doc: "topics the frame barrier also waits for"}
nodes:
  - name: depth
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: $(arg depth_exec)
  - name: scenario
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: scenario
    params:
      scene: $(arg scene)
      wait_for: $(arg wait_for)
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
      /camera/left/image: $(arg renderer_image)
  - name: writer
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: image_writer
    params:
      topics: [/render/composite, /render/key, /render/mask, /stereo/depth]
      out_dir: $(arg out)
  - name: image_delay
    env: {ARGRAPH_LOCKSTEP: "1"}
    exec: relay
    params:
      delay_ms: $(arg image_delay_ms)
      slot_bytes: 2097152
    remaps:
      in: /scenario/image
      out: /scenario/image_delayed
