graph: broken
nodes:
  - name: talker
    exec: talker
    required: maybe
# expect: $FILE:5:15: node 'talker': required: expected true or false, got 'maybe'
