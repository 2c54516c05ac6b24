graph: broken
nodes:
  - name: talker
    exec: $(arg exec
# expect: $FILE:4:11: unterminated substitution '$(arg exec' (expected ')' after '$(')
