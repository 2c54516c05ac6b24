graph: broken
nodes:
  talker:
    exec: talker
# expect: $FILE:3:3: nodes: expected a list of nodes (- name: .. exec: ..), got a map
