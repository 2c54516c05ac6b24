# Every error is reported, not just the first.
graph: broken
nodes:
  - name: talker
    exec: talker
    params: {rate: 0}
  - name: listener
    exec: nowhere_to_be_found
  - name: talker
    exec: listener
    respawn: yes please
# expect: $FILE:6:20: parameter 'rate' of node 'talker': 0 is out of range (expected 1 <= rate <= 100)
# expect: $FILE:8:11: node 'listener': executable 'nowhere_to_be_found' not found (looked in the argraph binary folder and PATH)
# expect: $FILE:9:11: duplicate node name 'talker' (first defined at $FILE:4:5)
# expect: $FILE:11:14: node 'talker': respawn: expected true, false or {max_tries: N, backoff_s: S, backoff_max_s: S}, got 'yes please'
