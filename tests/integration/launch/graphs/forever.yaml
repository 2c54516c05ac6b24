# Nodes that run until stopped; `stubborn` ignores SIGTERM when asked to.
graph: launch_it_forever
args:
  stubborn: {default: false, doc: "whether the second node ignores SIGTERM"}
nodes:
  - name: first
    exec: launch_probe_a
  - name: second
    exec: launch_probe_b
    params: {ignore_term: $(arg stubborn)}
