- name: talker
  exec: talker
# expect: $FILE:1:1: expected a map with keys graph, args, include, nodes at top level, got a list
