graph: broken
include:
  - file: inc/syntax.yaml
nodes:
  - name: talker
    exec: talker
# expect: $DIR/inc/syntax.yaml:6:1: YAML syntax error: end of map flow not found
