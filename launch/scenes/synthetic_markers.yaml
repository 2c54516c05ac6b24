# The ArUco markers of the synthetic room (libs/camera synthetic.h): on the table top
# (z = 0.7605 m), marker frame x east, y north, z up = the world's axes.
dictionary: DICT_6X6_250
# The markers are small (40-60 px) and seen obliquely: edge-fitted (AprilTag) corners keep the
# camera within ~0.1 % of its distance, cornerSubPix's within 1-5 % (tests/unit/camera).
corner_refinement: apriltag
objects:
  - {name: m0, type: marker, id: 0, size_m: 0.18, T_world_object: "-0.3,0.85,0.7605,0,0,0,1"}
  - {name: m1, type: marker, id: 1, size_m: 0.18, T_world_object: "0.3,0.85,0.7605,0,0,0,1"}
  - {name: m2, type: marker, id: 2, size_m: 0.18, T_world_object: "0.3,1.17,0.7605,0,0,0,1"}
