graph: broken
args:
  side:
    doc: "left or right"
nodes:
  - name: talker
    exec: talker
    params: {message: $(arg side)}
# expect: $FILE:3:3: argument 'side' has no default and is not given (expected side:=VALUE on the command line)
