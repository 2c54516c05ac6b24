graph: broken
nodes:
  - name: talker
    exec: $(find talker)
# expect: $FILE:4:11: unknown substitution $(find talker) (expected $(arg NAME), $(env NAME [DEFAULT]) or $(dirname))
