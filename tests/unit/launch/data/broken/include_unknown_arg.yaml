graph: broken
include:
  - file: inc/needs_side.yaml
    args:
      side: left
      colour: red
# expect: $FILE:6:7: include passes argument 'colour', which '$DIR/inc/needs_side.yaml' does not declare (declared: side, rate)
