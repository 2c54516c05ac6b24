# Nominal pinhole model of Aravis's fake GigE Vision camera (arv-fake-gv-camera-0.8: 512x512,
# no lens): the default calibration of launch/live.yaml, so that the tracker and renderer have
# a camera without a calibration session. A real camera needs its own file (calibrator).
format: argraph.camera/1
name: fake_gv
frame_id: camera_left
width_px: 512
height_px: 512
distortion_model: plumb_bob
K: [600, 0, 255.5, 0, 600, 255.5, 0, 0, 1]
D: [0, 0, 0, 0, 0]
P: [600, 0, 255.5, 0, 0, 600, 255.5, 0, 0, 0, 1, 0]
