# Right camera of launch/live_stereo.yaml's default rig: a second fake GigE Vision camera with
# the same nominal intrinsics as aravis_fake_gv.yaml, 12 cm to the right, already rectified
# (R = I, P with Tx = -fx * baseline = -72 px m). A real rig needs `calibrator stereo`.
format: argraph.camera/1
name: fake_gv_right
frame_id: camera_right
width_px: 512
height_px: 512
distortion_model: plumb_bob
K: [600, 0, 255.5, 0, 600, 255.5, 0, 0, 1]
D: [0, 0, 0, 0, 0]
R: [1, 0, 0, 0, 1, 0, 0, 0, 1]
P: [600, 0, 255.5, -72, 0, 600, 255.5, 0, 0, 0, 1, 0]
