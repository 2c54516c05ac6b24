# Virtual cubes dropped into the opencv-doc chessboard session (a person holding a 9x6 board
# in an office, /usr/share/doc/opencv-doc/examples/data/left*.jpg, right*.jpg): start poses in
# the rectified left camera frame (metres, scale of the 25 mm squares the rig was calibrated
# with), above the board, the person and the desk; they fall down the screen onto whatever
# the stereo depth shows there, and the board and the person hide what is behind them.
format: argraph.scene/1
objects:
  # Near the top of the image, 0.65 m away: in frames where the board or the person already
  # fills that spot a cube starts inside a real surface and is reported so (not placed).
  - {id: cube_a, box: [0.04, 0.04, 0.04], pose: [0.0, -0.26, 0.65, 0, 0, 0, 1], color: [0.2, 0.45, 0.85, 1], drop: true}
  - {id: cube_b, box: [0.04, 0.04, 0.04], pose: [0.15, -0.26, 0.65, 0, 0.2588, 0, 0.9659], color: [0.9, 0.75, 0.1, 1], drop: true}
  - {id: cube_c, box: [0.035, 0.035, 0.035], pose: [-0.15, -0.26, 0.65, 0, 0, 0, 1], color: [0.85, 0.3, 0.8, 1], drop: true}
  # The board itself, registered by the tracker (launch/scenes/chessboard_board.yaml: the
  # board is the world, origin at its first inner corner, z into the board): a thin box over
  # the squares and a one-square border, behind its printed face. Used in mixed/model modes
  # (a phantom) and with collision:=mixed (the cubes land on it); ignored by zbuffer/depth.
  - {id: board, role: real, parent: world, box: [0.25, 0.175, 0.005], pose: [0.1, 0.0625, 0.0025, 0, 0, 0, 1]}
