graph: broken
nodes:
  - name: talker
    exec: talker
    exec: listener
# expect: $FILE:5:5: duplicate key 'exec' in node 'talker' (first at line 4)
