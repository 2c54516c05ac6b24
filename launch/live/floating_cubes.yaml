# Two virtual cubes held in front of the camera (camera frame: x right, y down, z forward;
# metres), not dropped: a live scene that needs no depth. Used by tests/integration/pipeline.
format: argraph.scene/1
objects:
  - {id: cube_a, box: [0.2, 0.2, 0.2], pose: [-0.15, 0.0, 1.5, 0, 0.3827, 0, 0.9239], color: [0.2, 0.45, 0.85, 1]}
  - {id: cube_b, box: [0.15, 0.15, 0.15], pose: [0.2, 0.1, 1.2, 0, 0, 0, 1], color: [0.9, 0.75, 0.1, 1]}
