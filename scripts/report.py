#!/usr/bin/env python3
"""Builds out/demo/summary.json, figure8.png and report.html from a `make demo` run.

Reads the pictures image_writer wrote (out/demo/<session>/<mode>/), the recorded input
sessions (out/demo/sessions/*.mcap, with the synthetic room's true depth) and each run's
session.mcap (every topic of the run; MCAP log_time = when the recorder took a message),
with the reference `mcap` reader. FlatBuffers payloads are decoded with a small table reader
below (RawImage, PlacementResult), so no generated Python code is needed.
Usage: report.py OUT_DIR
"""
import glob
import html
import json
import math
import os
import struct
import sys

import numpy as np
from mcap.reader import make_reader
from PIL import Image, ImageDraw


# --- a minimal FlatBuffers table reader -----------------------------------------------------
class Table:
    def __init__(self, buf, pos):
        self.buf, self.pos = buf, pos
        vt = pos - struct.unpack_from("<i", buf, pos)[0]
        self.vt, self.vt_len = vt, struct.unpack_from("<H", buf, vt)[0]

    @staticmethod
    def root(buf):
        return Table(buf, struct.unpack_from("<I", buf, 0)[0])

    def _field(self, i):
        o = 4 + 2 * i
        if o >= self.vt_len:
            return 0
        return struct.unpack_from("<H", self.buf, self.vt + o)[0]

    def scalar(self, i, fmt, default=0):
        o = self._field(i)
        return struct.unpack_from("<" + fmt, self.buf, self.pos + o)[0] if o else default

    def struct_at(self, i):
        o = self._field(i)
        return self.pos + o if o else None

    def _vector(self, i):
        o = self._field(i)
        if not o:
            return None, 0
        p = self.pos + o
        p += struct.unpack_from("<I", self.buf, p)[0]
        return p + 4, struct.unpack_from("<I", self.buf, p)[0]

    def string(self, i):
        p, n = self._vector(i)
        return bytes(self.buf[p:p + n]).decode() if p else ""

    def bytes(self, i):
        p, n = self._vector(i)
        return self.buf[p:p + n] if p else b""

    def structs(self, i, size):
        p, n = self._vector(i)
        return [p + k * size for k in range(n)] if p else []


def raw_image(data):
    t = Table.root(data)
    w, h, step = t.scalar(2, "I"), t.scalar(3, "I"), t.scalar(5, "I")
    enc = t.string(4)
    px = t.bytes(6)
    if enc == "32FC1":
        return np.frombuffer(px, dtype="<f4", count=h * step // 4).reshape(h, step // 4)[:, :w]
    return enc, w, h, px


def placement_result(data):
    t = Table.root(data)
    pose_at = t.struct_at(3)
    pose = struct.unpack_from("<7d", data, pose_at) if pose_at is not None else None
    contacts = [struct.unpack_from("<3d", data, p) for p in t.structs(4, 24)]
    return {"stamp_ns": t.scalar(0, "Q"), "object_id": t.string(1), "status": t.scalar(2, "B"),
            "pose": pose, "contacts": contacts, "steps": t.scalar(5, "I"),
            "queries": t.scalar(6, "Q"), "ms": t.scalar(7, "d")}


STATUS = ["rested", "no_support", "left_image", "started_in_collision", "step_budget_exhausted",
          "stopped_at_contact", "invalid_request"]


def messages(path, topics=None):
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages(topics=topics):
            yield channel.topic, msg


def read_pfm(path):
    with open(path, "rb") as f:
        kind = f.readline().strip()
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        a = np.fromfile(f, dtype="<f4" if scale < 0 else ">f4", count=w * h * (3 if kind == b"PF" else 1))
    return np.flipud(a.reshape(h, w, -1)[:, :, 0] if kind == b"PF" else a.reshape(h, w))


def percentile(v, p):
    return float(np.percentile(v, p)) if len(v) else None


# --- per run ----------------------------------------------------------------------------------
def run_summary(run_dir, truth_depths, fx, baseline):
    s = {"composites": sorted(os.path.basename(p) for p in glob.glob(f"{run_dir}/render_composite_*.png"))}
    mcap_path = f"{run_dir}/session.mcap"
    if not os.path.exists(mcap_path):
        return s
    log = {}       # topic -> {stamp: log_time}
    results = []
    for topic, m in messages(mcap_path):
        log.setdefault(topic, {})[m.publish_time] = m.log_time
        if topic == "/placement/result":
            r = placement_result(m.data)
            r["log_time"] = m.log_time
            results.append(r)
    stages = {"depth_ms": [], "placement_ms": [], "render_ms": [], "end_to_end_ms": []}
    for stamp, t_comp in log.get("/render/composite", {}).items():
        t_in = log.get("/camera/right/image", {}).get(stamp) or log.get("/camera/left/image", {}).get(stamp)
        t_depth = log.get("/stereo/depth", {}).get(stamp)
        t_img = log.get("/scenario/image", {}).get(stamp)
        res = [r["log_time"] for r in results if r["stamp_ns"] == stamp]
        if t_in and t_depth:
            stages["depth_ms"].append((t_depth - t_in) / 1e6)
        if t_depth and res:
            stages["placement_ms"].append((max(res) - t_depth) / 1e6)
        if t_img:
            stages["render_ms"].append((t_comp - t_img) / 1e6)
        if t_in:
            stages["end_to_end_ms"].append((t_comp - t_in) / 1e6)
    s["latency"] = {k: {"p50": percentile(v, 50), "p99": percentile(v, 99), "n": len(v)}
                    for k, v in stages.items()}
    s["placements"] = [{"object_id": r["object_id"], "status": STATUS[r["status"]] if r["status"] < len(STATUS) else r["status"],
                        "steps": r["steps"], "queries": r["queries"], "ms": r["ms"],
                        "contacts": len(r["contacts"])} for r in results]
    # Accuracy against ground truth where the session has it.
    depths = sorted(glob.glob(f"{run_dir}/stereo_depth_*.pfm"))
    if truth_depths and depths:
        bad2, abs_err, density = [], [], []
        for est_path, truth in zip(depths, truth_depths):
            est = read_pfm(est_path)
            if est.shape != truth.shape:
                continue
            known = np.isfinite(est) & (est > 0)
            density.append(float(known.mean()))
            d_true = fx * baseline / truth
            d_est = np.where(known, fx * baseline / np.where(known, est, 1), np.inf)
            bad2.append(float((np.abs(d_est - d_true) > 2).mean() * 100))
            abs_err.append(float(np.median(np.abs(est[known] - truth[known]))))
        s["depth_vs_truth"] = {"bad2_pct": float(np.mean(bad2)), "median_abs_err_m": float(np.mean(abs_err)),
                               "density": float(np.mean(density)), "frames": len(bad2)}
        # Placement: distance of each contact from the true surface along its pixel ray.
        stamps = sorted(log.get("/stereo/depth", {}).keys())
        errs = []
        for r in results:
            if r["stamp_ns"] not in stamps or stamps.index(r["stamp_ns"]) >= len(truth_depths):
                continue
            truth = truth_depths[stamps.index(r["stamp_ns"])]
            for (x, y, z) in r["contacts"]:
                if z <= 0:
                    continue
                u, v = int(round(fx * x / z + (truth.shape[1] - 1) / 2)), int(round(fx * y / z + (truth.shape[0] - 1) / 2))
                if 0 <= u < truth.shape[1] and 0 <= v < truth.shape[0]:
                    z_true = truth[v, u]
                    errs.append(abs(z - z_true) / (z * z / (fx * baseline)))  # in disparity pixels
        if errs:
            s["contacts_vs_truth"] = {"median_px": float(np.median(errs)), "p90_px": percentile(errs, 90),
                                      "contacts": len(errs)}
    return s


def truth_of(session):
    if not os.path.exists(session):
        return []
    return [raw_image(m.data) for topic, m in messages(session, topics=["/truth/depth"])]


def figure8(out, panels):
    w, h = 640, 400
    sheet = Image.new("RGB", (2 * w + 30, 2 * h + 90), "white")
    d = ImageDraw.Draw(sheet)
    d.text((10, 8), "Figure 8 (Breen et al. 1996) on our data: occlusion / placement x model-based / depth-based", fill="black")
    for k, (title, path) in enumerate(panels):
        x, y = 10 + (k % 2) * (w + 10), 30 + (k // 2) * (h + 30)
        d.text((x, y), title, fill="black")
        if path and os.path.exists(path):
            im = Image.open(path).convert("RGB")
            im.thumbnail((w, h - 16))
            sheet.paste(im, (x, y + 16))
        else:
            d.rectangle([x, y + 16, x + w - 1, y + h - 1], outline="gray")
            d.text((x + 20, y + h // 2), "not produced by this demo (see report)", fill="gray")
    sheet.save(f"{out}/figure8.png")


def main():
    out = sys.argv[1]
    summary = {"runs": {}}
    calib = f"{out}/data/chessboard_stereo.json"
    if os.path.exists(calib):
        try:
            summary["chessboard_stereo_calibration"] = json.load(open(calib))
        except ValueError:
            summary["chessboard_stereo_calibration"] = {"error": open(calib).read()[:500]}
    truths = {"synthetic_room": truth_of(f"{out}/sessions/synthetic_room.mcap")}
    optics = {"synthetic_room": (500.0, 0.12), "motorcycle": (994.978, 0.193001), "chessboard": (518.094, 0.0835)}
    for run_dir in sorted(glob.glob(f"{out}/*/*/")):
        session, mode = run_dir.rstrip("/").split("/")[-2:]
        if session in ("sessions", "data", "figures"):
            continue
        fx, b = optics.get(session, (1.0, 1.0))
        summary["runs"][f"{session}/{mode}"] = run_summary(run_dir.rstrip("/"), truths.get(session, []), fx, b)
    json.dump(summary, open(f"{out}/summary.json", "w"), indent=2)

    first_n = lambda pattern, k: (sorted(glob.glob(pattern))[k:k + 1] or [None])[0]
    first = lambda pattern: first_n(pattern, 0)
    figure8(out, [
        ("occlusion, model-based: registered chessboard phantom", f"{out}/figures/fig5_model_based.png"),
        ("occlusion, depth-based: Z-buffer from stereo depth", first(f"{out}/motorcycle/zbuffer/render_composite_*.png")),
        ("placement, model-based: cubes dropped onto the registered table (FCL)", first(f"{out}/synthetic_room/model/render_composite_*.png")),
        ("placement, depth-based: cubes dropped onto the table", first(f"{out}/synthetic_room/zbuffer/render_composite_*.png")),
    ])

    rows = []
    for name, r in summary["runs"].items():
        lat = r.get("latency", {})
        cell = lambda k: "%.1f / %.1f" % (lat[k]["p50"], lat[k]["p99"]) if lat.get(k, {}).get("p50") is not None else "-"
        acc = r.get("depth_vs_truth", {})
        con = r.get("contacts_vs_truth", {})
        rested = sum(1 for p in r.get("placements", []) if p["status"] == "rested")
        rows.append(f"<tr><td>{html.escape(name)}</td><td>{len(r['composites'])}</td><td>{cell('depth_ms')}</td>"
                    f"<td>{cell('placement_ms')}</td><td>{cell('render_ms')}</td><td>{cell('end_to_end_ms')}</td>"
                    f"<td>{rested}/{len(r.get('placements', []))}</td>"
                    f"<td>{'%.2f' % acc['bad2_pct'] if acc else '-'}</td>"
                    f"<td>{'%.2f' % con['median_px'] if con else '-'}</td></tr>")
    pictures = []
    for run_dir in sorted(glob.glob(f"{out}/*/*/")):
        comp = first(f"{run_dir}render_composite_*.png")
        if comp:
            rel = os.path.relpath(comp, out)
            pictures.append(f"<figure><img src='{rel}' width='480'><figcaption>{html.escape(os.path.dirname(rel))}</figcaption></figure>")
    side_by_side = ""
    for k in range(3):
        pair = [first_n(f"{out}/synthetic_room/{m}/render_composite_*.png", k) for m in ("zbuffer", "gt_depth")]
        if all(pair):
            cells = "".join(f"<figure><img src='{os.path.relpath(p, out)}' width='480'><figcaption>{html.escape(c)}</figcaption></figure>"
                            for p, c in zip(pair, ("stereo depth", "true depth")))
            side_by_side += f"<div>{cells}</div>"
    if not side_by_side:
        side_by_side = "<p>(not produced by this run)</p>"
    page = f"""<!doctype html><html><head><meta charset='utf-8'><title>argraph demo report</title>
<style>body{{font-family:sans-serif;margin:2em}} td,th{{padding:4px 8px;border-bottom:1px solid #ddd}}
figure{{display:inline-block;margin:6px}}</style></head><body>
<h1>argraph demo</h1>
<p>Recorded sessions replayed in lockstep through stereo depth, automatic placement (paper
section 5) and occlusion rendering (section 4). Figures and numbers below come from this run
(summary.json has them all).</p>
<h2>Figure 8</h2><img src='figure8.png' width='1000'>
<h2>Per-stage latency (ms, p50 / p99) and accuracy against ground truth</h2>
<table><tr><th>session / mode</th><th>frames</th><th>depth</th><th>placement</th><th>render</th>
<th>end to end</th><th>placements rested</th><th>depth bad-2.0 % (truth)</th><th>contact error px (truth)</th></tr>
{''.join(rows)}</table>
<h2>Stereo depth against the true depth (launch/experiments/gt_depth.yaml)</h2>
<p>The synthetic room replayed twice through the same graph: with stereo_depth, and with
truth_depth swapped in (one line of the launch file). Differences in where the cubes rest and
what hides them come from stereo errors alone.</p>{side_by_side}
<h2>Composites</h2>{''.join(pictures)}
</body></html>"""
    open(f"{out}/report.html", "w").write(page)
    print(f"report: {out}/report.html, {out}/summary.json, {out}/figure8.png")


if __name__ == "__main__":
    main()
