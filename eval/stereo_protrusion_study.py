#!/usr/bin/python3
"""Potential study for a stereo-depth re-segmentation of the handle tracker (not part of ajar).

On the frames of an `ajar_eval_stereo` run in which the handle was in view (truth visible >= 0.5)
but the tracker did not measure it, segment the region around the tracker's own (predicted) M_p
by depth instead of brightness: OpenCV SGBM disparity in the region, then a morphological top-hat
of the disparity (the disparity minus its opening with a disk wider than a handle), kept where it
is more than --min-protrusion-m in front of the local background. The handle stands 5-7 cm out of
its door, so this does not depend on its contrast against the door or the wall behind it.
Counts, per seed and for fully visible / partly occluded frames, how often a connected component
lies on the handle (> 60 % of its pixels inside the truth box grown by 4 px) and how often the
component nearest the prediction does (the one a tracker would take).

  STEREO_EVAL_CACHE=CACHE build/eval/ajar_eval_stereo RUN --seeds 200,...,213 --skip-axis 1 ...
  /usr/bin/python3 eval/stereo_protrusion_study.py CACHE RUN [--min-protrusion-m 0.03]

CACHE holds the rendered pairs (<seed>_<ss>_<frames>/<f>_l.png, _r.png, _truth.json) and RUN the
run's track_frames.csv. The rig is the sequence generator's (f = 525 px, principal point
(319.5, 239.5), baseline 9 cm, rectified).
"""
import argparse
import collections
import csv
import json
import math

import cv2
import numpy as np

F, CX, CY, BASELINE = 525.0, 319.5, 239.5, 0.09


def protrusion_components(left, right, centre, depth_m, a):
    """Connected components of the protrusion mask in a square region around `centre` (pixels)."""
    H, W = left.shape
    R = max(a.min_radius_px, a.radius_m * F / depth_m)
    u0, u1 = int(max(0, centre[0] - R)), int(min(W, centre[0] + R))
    v0, v1 = int(max(0, centre[1] - R)), int(min(H, centre[1] + R))
    if u1 - u0 < 20 or v1 - v0 < 20:
        return None
    dmin = int(max(0, math.floor(F * BASELINE / (depth_m + 0.4))))
    dmax = int(math.ceil(F * BASELINE / max(0.3, depth_m - 0.3)))
    nd = int(math.ceil((dmax - dmin + 1) / 16.0) * 16)
    a0 = max(0, u0 - dmin - nd)
    b = a.block
    sgbm = cv2.StereoSGBM_create(minDisparity=dmin, numDisparities=nd, blockSize=b, P1=8 * b * b, P2=32 * b * b,
                                 uniquenessRatio=10, speckleWindowSize=50, speckleRange=1)
    disp = sgbm.compute(left[v0:v1, a0:u1], right[v0:v1, a0:u1]).astype(np.float32)[:, u0 - a0:] / 16.0
    valid = disp > dmin
    d = np.where(valid, disp, 0).astype(np.float32)
    k = int(max(9, 2.2 * a.handle_width_m * F / depth_m)) | 1
    tophat = d - cv2.morphologyEx(d, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    mask = ((tophat > F * BASELINE * a.min_protrusion_m / depth_m ** 2) & valid).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    n, lab, st, cen = cv2.connectedComponentsWithStats(mask, connectivity=8)
    comps = []
    for i in range(1, n):
        if st[i, cv2.CC_STAT_AREA] < a.min_area_px:
            continue
        ys, xs = np.nonzero(lab == i)
        comps.append((float(np.hypot(cen[i, 0] + u0 - centre[0], cen[i, 1] + v0 - centre[1])), xs + u0, ys + v0))
    return comps


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cache")
    ap.add_argument("run")
    ap.add_argument("--supersample", default="3")
    ap.add_argument("--min-protrusion-m", type=float, default=0.03)
    ap.add_argument("--handle-width-m", type=float, default=0.03, help="top-hat disk: 2.2 x this width")
    ap.add_argument("--block", type=int, default=5, help="SGBM block size")
    ap.add_argument("--radius-m", type=float, default=0.12)
    ap.add_argument("--min-radius-px", type=float, default=60.0)
    ap.add_argument("--min-area-px", type=int, default=12)
    a = ap.parse_args()
    total = collections.Counter()
    per_seed = collections.defaultdict(collections.Counter)
    frames_of = {}
    for r in csv.DictReader(open(a.run + "/track_frames.csv")):
        if r["ss"] != a.supersample or r["in_view"] != "1" or float(r["visible"]) < 0.5:
            continue
        per_seed[r["seed"]]["in view"] += 1
        if r["status"] == "measured":
            per_seed[r["seed"]]["measured"] += 1
            continue
        if not r["mp_x"]:
            continue
        mp = np.array([float(r["mp_x"]), float(r["mp_y"]), float(r["mp_z"])])
        if mp[2] < 0.3:
            continue
        d = f"{a.cache}/{r['seed']}_{a.supersample}_{frames_of.setdefault(r['seed'], 120)}"
        truth = json.load(open(f"{d}/{r['frame']}_truth.json"))["truth"]
        h = [o for o in truth["objects"] if o.get("class") == "handle"][0]
        if not h.get("box"):
            continue
        bx, by, bw, bh = h["box"]
        left = cv2.imread(f"{d}/{r['frame']}_l.png", cv2.IMREAD_GRAYSCALE)
        right = cv2.imread(f"{d}/{r['frame']}_r.png", cv2.IMREAD_GRAYSCALE)
        centre = (F * mp[0] / mp[2] + CX, F * mp[1] / mp[2] + CY)
        comps = protrusion_components(left, right, centre, mp[2], a)
        if comps is None:
            continue
        key = "fully visible" if float(r["visible"]) >= 0.99 else "partly occluded"

        def on_handle(c):
            xs, ys = c[1], c[2]
            return ((xs >= bx - 4) & (xs <= bx + bw + 4) & (ys >= by - 4) & (ys <= by + bh + 4)).mean() > 0.6

        total[key + ": unmeasured frames"] += 1
        per_seed[r["seed"]]["unmeasured (" + key + ")"] += 1
        if any(on_handle(c) for c in comps):
            total[key + ": a component on the handle"] += 1
        if comps and on_handle(min(comps, key=lambda c: c[0])):
            total[key + ": the nearest component on the handle"] += 1
            per_seed[r["seed"]]["nearest on handle (" + key + ")"] += 1
    print("| seed | in view | measured | unmeasured, fully visible | of those: nearest protruding component on the handle |")
    print("|---|---|---|---|---|")
    for s in sorted(per_seed, key=int):
        c = per_seed[s]
        print(f"| {s} | {c['in view']} | {c['measured']} | {c['unmeasured (fully visible)']} | "
              f"{c['nearest on handle (fully visible)']} |")
    for k in sorted(total):
        print(f"{k}: {total[k]}")


if __name__ == "__main__":
    main()
