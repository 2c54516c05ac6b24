graph: broken
nodes:
  - name: talker
    exec: talker
    params:
      ids: [1, two, 3]
      gains: [0.5, -1]
# expect: $FILE:6:16: parameter 'ids' of node 'talker': element 2: expected int, got 'two'
# expect: $FILE:7:20: parameter 'gains' of node 'talker': element 2: -1 is out of range (expected 0 <= gains)
