# A long-running node and a required one that fails after a moment: the graph must stop.
graph: launch_it_required
nodes:
  - name: worker
    exec: launch_probe_a
  - name: boss
    exec: launch_probe_b
    params: {run_s: 1.0, exit_code: 5}
    required: true
  - name: late
    exec: launch_probe_a
