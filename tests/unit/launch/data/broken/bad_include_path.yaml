graph: broken
include:
  - file: inc/does_not_exist.yaml
# expect: $FILE:3:11: cannot open include file '$DIR/inc/does_not_exist.yaml': No such file or directory
