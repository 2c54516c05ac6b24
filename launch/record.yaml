# Records a camera source into an MCAP session: camera_grabber publishes N frames (and the
# calibration, latched), bag_recorder writes every topic; the graph stops when the camera is
# done (required) and the recorder closes the file with its summary.
#   argraph launch launch/record.yaml source:=synthetic:room frames:=30 output:=out/room.mcap
graph: $(env ARGRAPH_GRAPH record)
args:
  source: {doc: "camera source: aravis:ID, libcamera:N, files:GLOB, video:FILE, stereo:L,R, synthetic:room"}
  output: {doc: "MCAP file to write"}
  frames: {default: 0, doc: "frames to record (0: until stopped)"}
  rate: {default: 10, doc: "frames per second of file and synthetic sources"}
  calibration: {default: "", doc: "left camera calibration file (empty: the source's own)"}
  calibration_right: {default: "", doc: "right camera calibration file"}
  compression: {default: zstd, doc: "zstd, lz4 or none"}
nodes:
  - name: recorder
    exec: bag_recorder
    params:
      output: $(arg output)
      compression: $(arg compression)
      topics: [/camera/left/image, /camera/right/image, /camera/left/calibration,
               /camera/right/calibration, /truth/depth, /truth/tf]
  - name: camera
    exec: camera_grabber
    required: true
    params:
      source: $(arg source)
      frames: $(arg frames)
      frame_rate_hz: $(arg rate)
      calibration: $(arg calibration)
      calibration_right: $(arg calibration_right)
      wait_for_subscribers_s: 10
