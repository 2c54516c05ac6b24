graph: broken
include:
  - file: $(dirname)/include_cycle.yaml
# expect: $FILE:3:11: include cycle: '$FILE' is already being loaded
