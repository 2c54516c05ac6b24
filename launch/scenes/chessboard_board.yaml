# The tracker's target in the opencv-doc chessboard session: the 9x6 board itself (25 mm
# squares, the scale the rig was calibrated with) is the world; the tracker publishes the
# camera's pose relative to it on /tf and the detected corners on /markers.
dictionary: DICT_6X6_250
objects:
  - {name: board, type: chessboard, cols: 9, rows: 6, square_m: 0.025, T_world_object: "0,0,0,0,0,0,1"}
