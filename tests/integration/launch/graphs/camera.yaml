# Included twice by with_include.yaml: one short-lived probe per side.
args:
  side: {doc: "left or right"}
  run_s: 0.3
nodes:
  - name: camera_$(arg side)
    exec: launch_probe_a
    params: {message: "camera $(arg side)", run_s: $(arg run_s)}
    remaps: {image: /camera/$(arg side)/image}
