# Virtual objects dropped onto the synthetic room's table and floor (libs/camera
# synthetic.h); start poses in the left camera frame of each view, above the table top.
format: argraph.scene/1
objects:
  - {id: cube_center, box: [0.1, 0.1, 0.1], pose: [0.0, -0.35, 1.68, 0, 0, 0, 1], color: [0.2, 0.45, 0.85, 1], drop: true}
  - {id: cube_right, box: [0.08, 0.08, 0.08], pose: [0.33, -0.35, 1.69, 0, 0.2588, 0, 0.9659], color: [0.9, 0.75, 0.1, 1], drop: true}
  - {id: cube_near, box: [0.07, 0.07, 0.07], pose: [-0.12, -0.2, 1.43, 0, 0, 0, 1], color: [0.85, 0.3, 0.8, 1], drop: true}
