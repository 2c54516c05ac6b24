# An empty scene: launch/live.yaml's default (the composite is the camera image).
format: argraph.scene/1
objects: []
