# Two nodes in a chain: /src -> first -> /mid -> second -> /dst. The first node's
# executable is an argument, to swap relay for another node speaking the same topics.
graph: $(arg graph)
args:
  graph: {doc: "bus graph name (unique per test)"}
  first_exec: {default: relay, doc: "executable of the first node"}
nodes:
  - name: first
    exec: $(arg first_exec)
    remaps: {in: /src, out: /mid}
  - name: second
    exec: relay
    remaps: {in: /mid, out: /dst}
