graph: broken
nodes:
  - name: "my talker"
    exec: talker
# expect: $FILE:3:11: node name 'my talker' is invalid (expected letters, digits and '_', not starting with a digit)
