# Included by the broken suite: `side` has no default.
args:
  side: {doc: "left or right"}
  rate: {default: 30}
nodes:
  - name: camera_$(arg side)
    exec: talker
    params: {rate: $(arg rate)}
