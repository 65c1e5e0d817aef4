#!/usr/bin/python3
"""Scores the context ablation written by `ajar prior ablate` (Klingbeil §III-A) on a DoorDetect
split: handle AP@0.5 (VOC all-point) and recognition rate per variant, with the same protocol
code as the detector's evaluation (models/tools/eval_ap.py: load_split, evaluate).

usage: context_ablation.py ABLATION.jsonl --split test [--out-md FILE]
"""
import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "models", "tools"))
import eval_ap  # noqa: E402

VARIANTS = [("detector", "detector alone (NMS)"), ("prior", "+ location prior"), ("kmeans", "+ k-means"),
            ("band", "+ two-handle band")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("ablation")
    ap.add_argument("--split", default="test")
    ap.add_argument("--out-md", default=None)
    a = ap.parse_args()
    gts_list = eval_ap.load_split(a.split)
    by_stem = {}
    for line in open(a.ablation):
        if line.strip():
            j = json.loads(line)
            by_stem[os.path.splitext(os.path.basename(j["image"]))[0]] = j
    rows = ["| variant | handle AP@0.5 | recognition rate | boxes per image |", "|---|---|---|---|"]
    for key, label in VARIANTS:
        dets, gts, nbox = [], [], 0
        for ip, gb, gc in gts_list:
            j = by_stem.get(os.path.splitext(os.path.basename(ip))[0], {})
            v = (j.get("context_variants") or {}).get(key, [])
            d = [(b["box"][0], b["box"][1], b["box"][0] + b["box"][2], b["box"][1] + b["box"][3], b["score"], 1) for b in v]
            nbox += len(d)
            dets.append(d)
            gts.append((gb, gc))
        r = eval_ap.evaluate(dets, gts)
        rows.append(f"| {label} | {100 * r['ap50']['handle']:.1f} % | {100 * r['recognition_rate']:.1f} % "
                    f"({r['images_with_handle']} images with handles) | {nbox / max(1, len(gts)):.2f} |")
    md = "\n".join(rows) + "\n"
    if a.out_md:
        open(a.out_md, "w").write(md)
    print(md)


if __name__ == "__main__":
    main()
