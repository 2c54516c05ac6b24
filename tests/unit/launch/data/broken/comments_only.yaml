# Only comments: as empty as an empty file.
# expect: $FILE:1:1: empty launch file (expected a map with keys graph, args, include, nodes)
