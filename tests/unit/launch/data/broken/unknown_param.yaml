graph: broken
nodes:
  - name: talker
    exec: talker
    params:
      rate: 10
      colour: blue
# expect: $FILE:7:7: node 'talker' (exec 'talker') has no parameter 'colour' (its parameters: gain, gains, ids, message, mode, rate, tags, verbose)
