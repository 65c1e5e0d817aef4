#!/usr/bin/env python3
"""Draws the truth of `ajar synth` datasets onto their frames and tiles them into one PNG.

    datasets/tools/contact_sheet.py --out datasets/contact_sheet.png \
        datasets/samples/mixed:0-7 datasets/samples/sequence:0,8,16,24,32,39

Each argument is DATASET[:FRAMES] (FRAMES: comma list and a-b ranges; default all).
Drawn per frame: handle boxes (green, target thicker), door / cabinet-door boxes (orange),
p1 (red dot), p2 (magenta dot), the KMR-iiwa task frame projected from p1 (x red, y green,
z blue, 6 cm long), and a label: frame, kind, handle type, visible fraction, events.
Needs python3-opencv, python3-numpy, python3-yaml (Debian packages).
"""
import argparse
import json
import pathlib

import cv2
import numpy as np
import yaml


def parse_frames(spec, count):
    if not spec:
        return list(range(count))
    out = []
    for part in spec.split(","):
        if "-" in part:
            a, b = part.split("-")
            out.extend(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return [i for i in out if 0 <= i < count]


def quat_to_matrix(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def project(K, p):
    p = np.asarray(p, dtype=float)
    if p[2] <= 1e-6:
        return None
    uv = K @ (p / p[2])
    return uv[:2]


def pt(uv, scale):
    # Truth pixels have (0,0) at the centre of the top-left pixel; cv2 draws in the same grid.
    return (int(round(uv[0] * scale)), int(round(uv[1] * scale)))


def draw_frame(dataset, truth, K, tile_w):
    img = cv2.imread(str(dataset / truth["image"]), cv2.IMREAD_COLOR)
    scale = tile_w / img.shape[1]
    img = cv2.resize(img, (tile_w, int(round(img.shape[0] * scale))), interpolation=cv2.INTER_AREA)
    label = [f"#{truth['frame']} {truth.get('kind', '')}"]
    for o in truth["objects"]:
        box = o.get("box")
        target = o.get("target", False)
        if o["class"] != "handle":
            if box:
                x, y, w, h = box
                cv2.rectangle(img, pt((x, y), scale), pt((x + w, y + h), scale), (0, 140, 255), 1)
            continue
        if box:
            x, y, w, h = box
            cv2.rectangle(img, pt((x, y), scale), pt((x + w, y + h), scale), (0, 255, 0), 2 if target else 1)
        tf = o.get("task_frame")
        if tf:
            R = quat_to_matrix(tf["orientation"])
            origin = np.array(tf["position"])
            o_uv = project(K, origin)
            for axis, colour in ((0, (0, 0, 255)), (1, (0, 255, 0)), (2, (255, 0, 0))):
                end_uv = project(K, origin + 0.06 * R[:, axis])
                if o_uv is not None and end_uv is not None:
                    cv2.line(img, pt(o_uv, scale), pt(end_uv, scale), colour, 2, cv2.LINE_AA)
        if o.get("p1_img"):
            cv2.circle(img, pt(o["p1_img"], scale), 3, (0, 0, 255), -1, cv2.LINE_AA)
        if o.get("p2_img"):
            cv2.circle(img, pt(o["p2_img"], scale), 3, (255, 0, 255), -1, cv2.LINE_AA)
        if target:
            label.append(f"{o.get('type')} vis {o.get('visible', 0):.2f}")
    if truth.get("events"):
        label.append("+".join(truth["events"]))
    text = " ".join(label)
    cv2.rectangle(img, (0, 0), (img.shape[1], 16), (0, 0, 0), -1)
    cv2.putText(img, text, (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("datasets", nargs="+", help="DATASET[:FRAMES]")
    ap.add_argument("--out", required=True, help="output PNG")
    ap.add_argument("--cols", type=int, default=4)
    ap.add_argument("--tile-width", type=int, default=320)
    args = ap.parse_args()
    tiles = []
    for spec in args.datasets:
        path, _, frames = spec.partition(":")
        dataset = pathlib.Path(path)
        rig = yaml.safe_load((dataset / "rig.yaml").read_text())
        K = np.array(rig["left"]["camera_matrix"]["data"], dtype=float).reshape(3, 3)
        lines = [json.loads(l) for l in (dataset / "truth.jsonl").read_text().splitlines() if l.strip()]
        for i in parse_frames(frames, len(lines)):
            tiles.append(draw_frame(dataset, lines[i], K, args.tile_width))
    if not tiles:
        raise SystemExit("contact_sheet: no frames selected")
    h = max(t.shape[0] for t in tiles)
    tiles = [cv2.copyMakeBorder(t, 0, h - t.shape[0], 0, 0, cv2.BORDER_CONSTANT) for t in tiles]
    while len(tiles) % args.cols:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[r:r + args.cols]) for r in range(0, len(tiles), args.cols)]
    sheet = np.vstack(rows)
    if not cv2.imwrite(args.out, sheet, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise SystemExit(f"contact_sheet: cannot write {args.out}")
    print(f"contact_sheet: wrote {args.out} ({len(tiles)} tiles)")


if __name__ == "__main__":
    main()
