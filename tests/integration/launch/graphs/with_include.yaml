# A graph built from an included file, once per camera side.
graph: launch_it_include
include:
  - file: camera.yaml
    args: {side: left}
  - file: $(dirname)/camera.yaml
    args: {side: right, run_s: 0.4}
