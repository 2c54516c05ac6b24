# Two short-lived probe nodes; the graph ends cleanly when both have exited.
graph: launch_it_two
args:
  message: {default: hi, doc: "what the talker prints"}
nodes:
  - name: talker
    exec: launch_probe_a
    params:
      message: $(arg message)
      run_s: 0.5
      rate: 20
      gains: [0.5, 1.5]
      ids: [1, 2, 3]
      tags: [x, y]
      stderr_line: "talker on stderr"
    remaps:
      /out: /chatter
    env:
      PROBE_ENV: from_launch
    qos:
      /chatter: {reliability: reliable, history: 1}
  - name: listener
    exec: launch_probe_b
    ns: /group
    params:
      run_s: 0.5
    remaps:
      /in: /chatter
