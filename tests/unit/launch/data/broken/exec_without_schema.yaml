graph: broken
nodes:
  - name: talker
    exec: noschema
# expect: $FILE:4:11: node 'talker': exec 'noschema' gives no parameter schema: '/fake/bin/noschema --params-schema' exited with code 1
