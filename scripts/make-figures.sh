#!/usr/bin/env bash
# Makes the occlusion figures of docs/figures/ (the paper's Figures 5 and 6 on real data):
#   fig5_*  model-based: the chessboard of opencv-doc left06.jpg, registered with solvePnP,
#           drawn as a phantom that hides the virtual cubes behind it;
#   fig6_*  depth-based: the Middlebury 2014 Motorcycle (python3-skimage, quarter size) with
#           its ground-truth disparity; virtual cubes hidden by the bike, the floor and the
#           shelves, through the Z-buffer (--mode zbuffer) and a depth mesh (--mode mesh).
# Usage: scripts/make-figures.sh [BUILD_DIR]   (needs occlusion_renderer and
#        render_figure_model_based built in BUILD_DIR/bin, and /usr/bin/python3 with numpy
#        and skimage: python3-numpy, python3-skimage)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$here/build}
bin=$build/bin
out=${2:-$here/docs/figures}
py=/usr/bin/python3
data=/usr/share/doc/opencv-doc/examples/data
skdata=$($py -c 'import skimage, os; print(os.path.join(os.path.dirname(skimage.__file__), "data"))')
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$out"

# --- Figure 5: model-based occlusion ------------------------------------------------------
"$bin/render_figure_model_based" "$data/left06.jpg" "$data/left_intrinsics.yml" "$out"

# --- Figure 6: depth-based occlusion ------------------------------------------------------
# Ground-truth disparity to PFM, and the calibration of the quarter-size images (from the
# skimage.data.stereo_motorcycle docstring: f 994.978, cx 311.193, cy 254.877, doffs 31.086,
# baseline 193.001 mm). A depth mesh of the same depth map (3 px grid, no triangle across a
# jump of more than 5 %) for --mode mesh.
$py - "$skdata" "$tmp" <<'PY'
import sys, numpy as np
skdata, tmp = sys.argv[1], sys.argv[2]
d = np.load(skdata + "/motorcycle_disp.npz")["arr_0"].astype(np.float32)
d[~np.isfinite(d)] = np.inf
h, w = d.shape
with open(tmp + "/disp.pfm", "wb") as f:
    f.write(b"Pf\n%d %d\n-1.0\n" % (w, h))
    f.write(np.ascontiguousarray(d[::-1]).astype("<f4").tobytes())
f, cx, cy, doffs, b = 994.978, 311.193, 254.877, 31.086, 193.001
with open(tmp + "/calib.txt", "w") as c:
    c.write("cam0=[%g 0 %g; 0 %g %g; 0 0 1]\ncam1=[%g 0 %g; 0 %g %g; 0 0 1]\n"
            "doffs=%g\nbaseline=%g\nwidth=%d\nheight=%d\nndisp=128\n"
            % (f, cx, f, cy, f, cx + doffs, f, cy, doffs, b, w, h))
z = f * b / 1000.0 / (d + doffs)
step = 3
vs, us = np.mgrid[0:h:step, 0:w:step]
zz = z[vs, us]
with open(tmp + "/mesh.obj", "w") as m:
    for v, u, zv in zip(vs.ravel(), us.ravel(), zz.ravel()):
        zv = zv if np.isfinite(zv) else 0.0
        m.write("v %.5f %.5f %.5f\n" % ((u - cx) / f * zv, (v - cy) / f * zv, zv))
    rows, cols = vs.shape
    def ok(*zs):
        zs = np.array(zs)
        return np.all(np.isfinite(zs)) and zs.max() < 1.05 * zs.min()
    for j in range(rows - 1):
        for i in range(cols - 1):
            a, bb, c, e = j * cols + i, j * cols + i + 1, (j + 1) * cols + i, (j + 1) * cols + i + 1
            if ok(zz[j, i], zz[j, i + 1], zz[j + 1, i]):
                m.write("f %d %d %d\n" % (a + 1, bb + 1, c + 1))
            if ok(zz[j, i + 1], zz[j + 1, i + 1], zz[j + 1, i]):
                m.write("f %d %d %d\n" % (bb + 1, e + 1, c + 1))
PY
objects=(
  # behind the bike, between it and the shelves: the top shows above the tank and seat
  --object "box:0.4,0.4,0.4:0.0,-0.25,3.0,0.15158,0.29896,-0.00437,0.94214:0.2,0.6,1.0"
  # through the rear wheel: spokes and tyre cut it
  --object "box:0.3,0.3,0.3:-0.3,0.16,2.55,-0.13764,0.38505,0.05819,0.91072:0.2,0.85,0.3"
  # behind the front wheel and fork
  --object "box:0.35,0.35,0.35:0.8,0.25,2.6,0.12690,-0.24238,0.05487,0.96028:1.0,0.8,0.15"
  # sunk into the floor in front of the bike
  --object "box:0.2,0.2,0.2:-0.5,0.40,2.8,0,0.34290,0,0.93937:0.9,0.3,0.9"
)
common=(--image "$skdata/motorcycle_left.png" --disparity "$tmp/disp.pfm"
        --middlebury-calib "$tmp/calib.txt" "${objects[@]}")
"$bin/occlusion_renderer" "${common[@]}" --mode none --out "$out/fig6_depth_none.png"
"$bin/occlusion_renderer" "${common[@]}" --mode zbuffer --out "$out/fig6_depth_zbuffer.png" \
  --key-out "$out/fig6_depth_key.png" --mask-out "$out/fig6_depth_mask.png"
"$bin/occlusion_renderer" "${common[@]}" --mesh "$tmp/mesh.obj" --mode mesh \
  --out "$out/fig6_depth_mesh.png"

# Side-by-side panels for the README.
$py - "$out" <<'PY'
import sys, numpy as np
from skimage import io
out = sys.argv[1]
def pair(a, b, name):
    io.imsave(out + "/" + name, np.hstack([io.imread(out + "/" + a), io.imread(out + "/" + b)]),
              check_contrast=False)
pair("fig5_model_none.png", "fig5_model_based.png", "fig5_model_based_pair.png")
pair("fig6_depth_none.png", "fig6_depth_zbuffer.png", "fig6_depth_based_pair.png")
PY
echo "make-figures: wrote $(ls "$out" | wc -l) files into $out"
