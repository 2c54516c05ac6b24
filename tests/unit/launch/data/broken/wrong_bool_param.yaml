graph: broken
nodes:
  - name: talker
    exec: talker
    params: {verbose: 1}
# expect: $FILE:5:23: parameter 'verbose' of node 'talker': expected bool (true or false), got '1'
