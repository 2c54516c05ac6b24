graph: broken
nodes:
  - name: talker
    exec: talker
    params:
      rate: 500
      gain: -0.5
# expect: $FILE:6:13: parameter 'rate' of node 'talker': 500 is out of range (expected 1 <= rate <= 100)
# expect: $FILE:7:13: parameter 'gain' of node 'talker': -0.5 is out of range (expected 0 <= gain <= 10)
