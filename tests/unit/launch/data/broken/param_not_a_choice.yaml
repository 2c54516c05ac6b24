graph: broken
nodes:
  - name: talker
    exec: talker
    params:
      mode: medium
# expect: $FILE:6:13: parameter 'mode' of node 'talker': expected one of: 'fast', 'slow', got 'medium'
