graph: broken
include:
  - file: inc/needs_side.yaml
    args: {rate: 5}
# expect: $FILE:3:11: include of '$DIR/inc/needs_side.yaml' does not set argument 'side', which has no default (expected it under args:)
