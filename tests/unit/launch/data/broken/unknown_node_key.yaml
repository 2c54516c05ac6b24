graph: broken
nodes:
  - name: talker
    exec: talker
    colour: blue
# expect: $FILE:5:5: unknown key 'colour' in node 'talker' (expected one of: name, exec, ns, params, remaps, env, respawn, required, qos, if)
