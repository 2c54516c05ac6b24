graph: broken
nodes:
  - name: talker
    exec: talker
    respawn: sometimes
  - name: listener
    exec: listener
    respawn: {max_tries: -1, backoff_s: 0}
# expect: $FILE:5:14: node 'talker': respawn: expected true, false or {max_tries: N, backoff_s: S, backoff_max_s: S}, got 'sometimes'
# expect: $FILE:8:26: node 'listener': respawn: max_tries: expected an integer >= 0, got '-1'
# expect: $FILE:8:41: node 'listener': respawn: backoff_s: expected a number > 0, got '0'
