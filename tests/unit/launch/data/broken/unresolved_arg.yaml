graph: broken
args:
  rate: 10
nodes:
  - name: talker
    exec: talker
    params:
      rate: $(arg rat)
# expect: $FILE:8:13: unresolved substitution $(arg rat): no argument 'rat' is declared (declared: rate)
