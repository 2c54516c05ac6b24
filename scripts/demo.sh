#!/usr/bin/env bash
# make demo: records sessions from real data (Middlebury Motorcycle from python3-skimage, the
# synthetic ground-truth room; the opencv-doc chessboard rig is calibrated), replays each one
# in lockstep through the pipeline of launch/demo.yaml for every occlusion mode, and writes
# the pictures, report.html and summary.json under out/demo/.
# Usage: scripts/demo.sh [BUILD_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$here/build}" && pwd)
bin=$build/bin
out=$here/out/demo
py=/usr/bin/python3
data=/usr/share/doc/opencv-doc/examples/data
skdata=$($py -c 'import skimage, os; print(os.path.join(os.path.dirname(skimage.__file__), "data"))')
export ARGRAPH_GRAPH=demo$$
export PATH=$bin:$PATH
start=$(date +%s)
step() { printf '[demo %4ss] %s\n' "$(( $(date +%s) - start ))" "$*"; }

rm -rf "$out"
mkdir -p "$out/data" "$out/sessions"

step "1/5 stereo calibration of the opencv-doc chessboard rig (13 pairs, 9x6 corners)"
"$bin/calibrator" stereo --left "$data/left[0-9]*.jpg" --right "$data/right[0-9]*.jpg" \
  --board chessboard:9x6:0.025 --out "$out/data/chessboard_stereo.yaml" --json \
  >"$out/data/chessboard_stereo.json" || step "   stereo calibration failed (see $out/data/chessboard_stereo.json)"

step "2/5 recording the sessions into MCAP"
# Middlebury 2014 Motorcycle at quarter size (python3-skimage): rectified pair; calibration
# from skimage.data.stereo_motorcycle's documentation (f, cx, cy, doffs, baseline / 4).
cat >"$out/data/motorcycle_left.yaml" <<YAML
format: argraph.camera/1
name: left
frame_id: camera_left
width_px: 741
height_px: 500
distortion_model: plumb_bob
K: [994.978, 0, 311.193, 0, 994.978, 254.877, 0, 0, 1]
D: [0, 0, 0, 0, 0]
P: [994.978, 0, 311.193, 0, 0, 994.978, 254.877, 0, 0, 0, 1, 0]
YAML
cat >"$out/data/motorcycle_right.yaml" <<YAML
format: argraph.camera/1
name: right
frame_id: camera_right
width_px: 741
height_px: 500
distortion_model: plumb_bob
K: [994.978, 0, 342.279, 0, 994.978, 254.877, 0, 0, 1]
D: [0, 0, 0, 0, 0]
P: [994.978, 0, 342.279, -192.031, 0, 994.978, 254.877, 0, 0, 0, 1, 0]
YAML
argraph launch "$here/launch/record.yaml" \
  "source:=stereo:$skdata/motorcycle_left.png,$skdata/motorcycle_right.png" frames:=1 \
  "calibration:=$out/data/motorcycle_left.yaml" "calibration_right:=$out/data/motorcycle_right.yaml" \
  "output:=$out/sessions/motorcycle.mcap" >"$out/sessions/motorcycle.log" 2>&1
argraph launch "$here/launch/record.yaml" source:=synthetic:room frames:=${ARGRAPH_DEMO_FRAMES:-12} rate:=10 \
  "output:=$out/sessions/synthetic_room.mcap" >"$out/sessions/synthetic_room.log" 2>&1
# The opencv-doc chessboard pairs (a person holding the board in an office), with the rig's
# calibration from step 1: stereo_depth rectifies them, the tracker registers the board.
if [ -s "$out/data/chessboard_stereo.yaml" ]; then
  argraph launch "$here/launch/record.yaml" \
    "source:=stereo:$data/left[0-9]*.jpg,$data/right[0-9]*.jpg" frames:=13 rate:=2 \
    "calibration:=$out/data/chessboard_stereo.yaml" \
    "output:=$out/sessions/chessboard.mcap" >"$out/sessions/chessboard.log" 2>&1
fi
for s in motorcycle synthetic_room chessboard; do
  [ -s "$out/sessions/$s.mcap" ] || continue
  step "   $s: $(argraph bag info "$out/sessions/$s.mcap" --json | $py -c 'import json,sys; d=json.load(sys.stdin); print(sum(c["count"] for c in d["channels"]), "messages")' 2>/dev/null || echo recorded)"
done

step "3/5 replaying each session in lockstep through depth -> placement -> occlusion"
replay() {  # SESSION MODE SCENE [ARGS...]: one lockstep replay through launch/demo.yaml
  local s=$1 mode=$2 scene=$3
  shift 3
  step "   $s, occlusion mode $mode"
  local run="$out/$s/$mode"
  mkdir -p "$run"
  if ! argraph launch "$here/launch/demo.yaml" "session:=$out/sessions/$s.mcap" \
      "scene:=$here/launch/scenes/$scene.yaml" "out:=$run" "mode:=$mode" "$@" >"$run/launch.log" 2>&1; then
    step "   FAILED: see $run/launch.log"
    tail -20 "$run/launch.log"
    exit 1
  fi
}
for s in motorcycle synthetic_room; do
  for mode in none zbuffer mesh; do
    replay "$s" "$mode" "$s"
  done
done
if [ -s "$out/sessions/chessboard.mcap" ]; then
  replay chessboard zbuffer chessboard_office "markers:=$here/launch/scenes/chessboard_board.yaml"
  # The board as a registered real object (the paper's section 6, mixed): the tracker finds
  # it in the rectified image the composites are drawn on; its model hides what is behind it
  # and catches falling cubes, the stereo depth does the rest (the person, the desk). The
  # frame barrier also waits for the tracker (/markers, published after its /tf).
  replay chessboard mixed chessboard_office "markers:=$here/launch/scenes/chessboard_board.yaml" \
    tracker_image:=/stereo/left/image_rect tracker_calibration:=/stereo/calibration \
    collision:=mixed "wait_for:=[/stereo/mesh, /markers]"
fi
# The paper's model-based methods: the tracker registers the room from its ArUco markers,
# the cubes fall onto the registered models of the table and the book (FCL), and those
# models hide what is behind them.
replay synthetic_room model synthetic_room_models collision:=model \
  "markers:=$here/launch/scenes/synthetic_markers.yaml"
# The paper's section 6, mixed: the stereo depth of the static background in the Z-buffer plus
# the registered models as phantoms; the cubes fall onto whichever they meet first.
replay synthetic_room mixed synthetic_room_models collision:=mixed \
  "markers:=$here/launch/scenes/synthetic_markers.yaml"

# The experiment of launch/experiments/gt_depth.yaml: the same graph with the session's true
# depth in place of stereo_depth, so that placement and occlusion are judged apart from
# stereo errors (the report shows both side by side).
step "   synthetic_room, true depth instead of stereo (launch/experiments/gt_depth.yaml)"
mkdir -p "$out/synthetic_room/gt_depth"
if ! argraph launch "$here/launch/experiments/gt_depth.yaml" "session:=$out/sessions/synthetic_room.mcap" \
    "scene:=$here/launch/scenes/synthetic_room.yaml" "out:=$out/synthetic_room/gt_depth" mode:=zbuffer \
    >"$out/synthetic_room/gt_depth/launch.log" 2>&1; then
  step "   FAILED: see $out/synthetic_room/gt_depth/launch.log"
  tail -20 "$out/synthetic_room/gt_depth/launch.log"
  exit 1
fi

step "4/5 the paper's figures (model-based and depth-based occlusion, figures 5 and 6)"
bash "$here/scripts/make-figures.sh" "$build" "$out/figures" >"$out/figures.log" 2>&1 \
  || step "   figures failed: see $out/figures.log"

step "5/5 report: summary.json, figure8.png, report.html"
"$build/venv/bin/python" "$here/scripts/report.py" "$out"
step "done: open $out/report.html (pictures in $out/*/*/, sessions in $out/sessions/)"
