graph: broken
nodes:
  - name: talker
    params: {rate: 10}
# expect: $FILE:3:5: node 'talker' has no exec (expected exec: NAME or PATH of an executable)
