# The synthetic room with its real objects registered as models (libs/camera synthetic.h,
# world frame: x east, y north, z up, metres): the paper's model-based methods. The tracker
# gives T_world_camera from the table's ArUco markers (launch/scenes/synthetic_markers.yaml);
# placement_solver (collision: model) drops the virtual cubes onto these boxes with FCL, and
# occlusion_renderer (mode: model) draws them as phantoms. Virtual cubes as in
# synthetic_room.yaml (start poses in the left camera frame of each view).
format: argraph.scene/1
objects:
  - {id: cube_center, box: [0.1, 0.1, 0.1], pose: [0.0, -0.35, 1.68, 0, 0, 0, 1], color: [0.2, 0.45, 0.85, 1], drop: true}
  - {id: cube_right, box: [0.08, 0.08, 0.08], pose: [0.33, -0.35, 1.69, 0, 0.2588, 0, 0.9659], color: [0.9, 0.75, 0.1, 1], drop: true}
  - {id: cube_near, box: [0.07, 0.07, 0.07], pose: [-0.12, -0.2, 1.43, 0, 0, 0, 1], color: [0.85, 0.3, 0.8, 1], drop: true}
  - {id: floor, role: real, parent: world, box: [6, 6, 0.05], pose: [0, 1, -0.025, 0, 0, 0, 1]}
  - {id: table_top, role: real, parent: world, box: [1.2, 0.8, 0.04], pose: [0, 1.0, 0.74, 0, 0, 0, 1]}
  - {id: table_leg_sw, role: real, parent: world, box: [0.05, 0.05, 0.72], pose: [-0.525, 0.675, 0.36, 0, 0, 0, 1]}
  - {id: table_leg_nw, role: real, parent: world, box: [0.05, 0.05, 0.72], pose: [-0.525, 1.325, 0.36, 0, 0, 0, 1]}
  - {id: table_leg_se, role: real, parent: world, box: [0.05, 0.05, 0.72], pose: [0.525, 0.675, 0.36, 0, 0, 0, 1]}
  - {id: table_leg_ne, role: real, parent: world, box: [0.05, 0.05, 0.72], pose: [0.525, 1.325, 0.36, 0, 0, 0, 1]}
  - {id: book, role: real, parent: world, box: [0.25, 0.2, 0.04], pose: [-0.275, 1.15, 0.78, 0, 0, 0, 1]}
  - {id: crate, role: real, parent: world, box: [0.4, 0.3, 0.35], pose: [1.1, 1.35, 0.175, 0, 0, 0, 1]}
