# Virtual cubes dropped onto the Middlebury 2014 Motorcycle (python3-skimage, quarter size):
# start poses in the rectified left camera frame (x right, y down, z forward, metres), above
# the seat, the tank and the floor; gravity is straight down the image (the paper's default).
format: argraph.scene/1
objects:
  - {id: cube_seat, box: [0.12, 0.12, 0.12], pose: [-0.28, -0.45, 2.45, 0, 0, 0, 1], color: [0.2, 0.45, 0.85, 1], drop: true}
  - {id: cube_tank, box: [0.10, 0.10, 0.10], pose: [0.05, -0.45, 2.40, 0, 0.2588, 0, 0.9659], color: [0.2, 0.75, 0.3, 1], drop: true}
  - {id: cube_floor, box: [0.2, 0.2, 0.2], pose: [0.69, -0.1, 2.3, 0, 0, 0, 1], color: [0.9, 0.75, 0.1, 1], drop: true}
  - {id: cube_rear, box: [0.15, 0.15, 0.15], pose: [-0.45, 0.1, 2.3, 0, 0, 0, 1], color: [0.85, 0.3, 0.8, 1], drop: true}
