graph: my graph/1
nodes: []
# expect: $FILE:1:8: graph: expected a name of letters, digits, '_', '-', '.', got 'my graph/1'
