graph: broken
nodez:
  - name: talker
    exec: talker
# expect: $FILE:2:1: unknown key 'nodez' in the launch file (expected one of: graph, args, include, nodes)
