graph: broken
nodes:
  - name: talker
    exec: talker
    qos:
      /chatter: {reliability: sometimes, slots: 0, depth: 3}
# expect: $FILE:6:31: node 'talker': qos: '/chatter': reliability: expected reliable or best_effort, got 'sometimes'
# expect: $FILE:6:49: node 'talker': qos: '/chatter': slots: expected an integer >= 1, got '0'
# expect: $FILE:6:52: unknown key 'depth' in node 'talker': qos: '/chatter' (expected one of: reliability, history, slots, slot_bytes)
