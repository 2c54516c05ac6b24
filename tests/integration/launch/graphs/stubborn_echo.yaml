# An echo node that ignores SIGTERM: killed with SIGKILL, it leaves segments behind that the
# launcher's guardian must remove.
graph: $(arg graph)
args:
  graph: {doc: "bus graph name (unique per test)"}
nodes:
  - name: echo
    exec: launch_echo
    params: {ignore_term: true}
    remaps: {in: /src, out: /dst}
