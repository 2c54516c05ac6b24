graph: broken
nodes:
  - name: talker
    exec: talker
  - name: talker
    exec: listener
# expect: $FILE:5:11: duplicate node name 'talker' (first defined at $FILE:3:5)
