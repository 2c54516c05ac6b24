# Parameters checked against the schema the real executable prints.
graph: launch_it_bad
nodes:
  - name: talker
    exec: launch_probe_a
    params:
      colour: red
      rate: 500
  - name: other
    exec: launch_probe_b
    params:
      run_s: soon
