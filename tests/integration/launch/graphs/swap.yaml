# The talker's executable comes from an argument: swap it without editing this file.
graph: launch_it_swap
args:
  talker_exec: {default: launch_probe_a, doc: "executable of the talker"}
nodes:
  - name: talker
    exec: $(arg talker_exec)
    params: {run_s: 0.2, message: swapped}
