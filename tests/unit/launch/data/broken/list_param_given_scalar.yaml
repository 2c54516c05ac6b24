graph: broken
nodes:
  - name: talker
    exec: talker
    params:
      ids: 3
      rate: [1, 2]
# expect: $FILE:6:12: parameter 'ids' of node 'talker': expected int_list, got '3'
# expect: $FILE:7:13: parameter 'rate' of node 'talker': expected int, got a list
