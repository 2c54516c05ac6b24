# launch/live.yaml with recording: the same graph plus a bag_recorder of every topic (or of
# `topics`), started first so it sees the latched calibration and scene; it writes the
# summary when the graph stops (frames:=N, or SIGINT/SIGTERM to the launcher).
#   argraph launch launch/live_record.yaml output:=session.mcap [source:=aravis:ID ...]
# Replay: argraph bag play session.mcap (or launch/demo.yaml session:=session.mcap).
graph: $(env ARGRAPH_GRAPH live)
args:
  output: {doc: "MCAP file to write"}
  topics: {default: "[]", doc: "topics to record, as [a, b] (empty: all)"}
  compression: {default: lz4, doc: "zstd, lz4 or none"}
  source: {default: "aravis:Aravis-Fake-GV01", doc: "camera source (see live.yaml)"}
  calibration: {default: $(dirname)/live/aravis_fake_gv.yaml, doc: "camera calibration file"}
  frames: {default: 0, doc: "stop after this many frames (0: until stopped)"}
  rate: {default: 0, doc: "acquisition frame rate, Hz (0: the camera's)"}
  markers: {default: $(dirname)/live/markers.yaml, doc: "tracker marker scene file"}
  scene: {default: $(dirname)/live/no_objects.yaml, doc: "scene file with the virtual objects"}
  mode: {default: model, doc: "occlusion mode"}
nodes:
  - name: recorder
    exec: bag_recorder
    params:
      output: $(arg output)
      topics: $(arg topics)
      compression: $(arg compression)
include:
  - file: live.yaml
    args:
      source: $(arg source)
      calibration: $(arg calibration)
      frames: $(arg frames)
      rate: $(arg rate)
      markers: $(arg markers)
      scene: $(arg scene)
      mode: $(arg mode)
