graph: broken
nodes:
  - name: talker
    exec: talker
    params:
      rate: fast
# expect: $FILE:6:13: parameter 'rate' of node 'talker': expected int, got 'fast'
