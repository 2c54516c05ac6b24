# Included by the broken suite: an unclosed flow map (error at the end of the file).
nodes:
  - name: listener
    exec: listener
    params: {rate: 1, gain: 2
