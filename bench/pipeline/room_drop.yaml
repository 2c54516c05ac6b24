# Virtual cubes dropped onto the synthetic room's table (camera frame of the left camera:
# x right, y down, z forward, metres), for bench_pipeline and the pipeline tests.
format: argraph.scene/1
objects:
  - {id: drop_a, box: [0.09, 0.09, 0.09], pose: [-0.05, -0.4, 1.6, 0, 0, 0, 1], color: [0.25, 0.5, 0.9, 1], drop: true}
  - {id: drop_b, box: [0.07, 0.07, 0.07], pose: [0.25, -0.4, 1.75, 0, 0.3827, 0, 0.9239], color: [0.95, 0.7, 0.15, 1], drop: true}
