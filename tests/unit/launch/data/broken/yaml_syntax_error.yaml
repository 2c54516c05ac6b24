graph: broken
nodes:
  - name: talker
    exec: talker
    params: {rate: [1, 2}
# expect: $FILE:5:25: YAML syntax error: illegal flow end
