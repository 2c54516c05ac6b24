# launch/live.yaml's default marker scene: one ArUco marker (DICT_6X6_250, id 0, 10 cm black
# square) lying flat at the world origin, world z up. Print it (cv::aruco::drawMarker) and lay
# it on the table; its centre is the world origin. Replace with your own (markers:=FILE).
dictionary: DICT_6X6_250
objects:
  - {name: origin, type: marker, id: 0, size_m: 0.1, T_world_object: "0,0,0,0,0,0,1"}
