graph: broken
nodes:
  - exec: talker
# expect: $FILE:3:5: node #1 has no name (expected name: NAME)
