graph: broken
nodes:
  - name: talker
    exec: no_such_executable_anywhere
# expect: $FILE:4:11: node 'talker': executable 'no_such_executable_anywhere' not found (looked in the argraph binary folder and PATH)
