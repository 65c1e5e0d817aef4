#!/usr/bin/python3
"""VOC all-point AP@0.5 per class, mAP and handle recognition rate of the exported detector
on a DoorDetect split, run through OpenCV dnn (cv2.dnn.readNetFromONNX), plus the median
inference time.

  /usr/bin/python3 models/tools/eval_ap.py --split test [--model models/handle_detector.onnx] [--tiles 2 [--tile-merge fusion|nms]]

Protocol: letterbox (top-left, pad 114), RGB, 1/255; score threshold 0.01; class-aware NMS
(cv2.dnn.NMSBoxes per class, IoU 0.5); at most 100 detections per image (highest scores).
A detection is a true positive if IoU >= 0.5 with a not-yet-matched ground-truth box of its
class (greedy by score). AP = VOC all-point interpolated area under precision/recall.
Recognition rate: over images with >= 1 labelled handle, the fraction whose top-scoring handle
detection has IoU > 0.5 with some labelled handle.
"""
import argparse
import glob
import json
import os
import statistics
import sys
import time

import cv2
import numpy as np

CLASSES = ["door", "handle", "cabinet_door", "refrigerator_door"]
DATA = os.environ.get("DOORDETECT", "/work/shared/datasets/doordetect")
HERE = os.path.dirname(os.path.abspath(__file__))


def read_yolo_labels(path, w, h):
    """YOLO label file (class cx cy w h, normalised) -> ([x1, y1, x2, y2] in pixels of a w x h image, classes);
    a missing file is an image without labels."""
    boxes, cls = [], []
    if os.path.exists(path):
        for line in open(path):
            p = line.split()
            if len(p) < 5:
                continue
            c, cx, cy, bw, bh = int(p[0]), *map(float, p[1:5])
            boxes.append([(cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h])
            cls.append(c)
    return boxes, cls


def load_split(split, root=DATA):
    """[(image_path, boxes float32 (n,4) xyxy pixels, classes int (n,))]"""
    out = []
    for ip in sorted(glob.glob(os.path.join(root, split, "images", "*.jpg"))):
        stem = os.path.splitext(os.path.basename(ip))[0]
        lp = os.path.join(root, split, "labels", stem + ".txt")
        img = cv2.imread(ip)
        h, w = img.shape[:2]
        boxes, cls = read_yolo_labels(lp, w, h)
        out.append((ip, np.array(boxes, np.float32).reshape(-1, 4), np.array(cls, np.int64)))
    return out


def letterbox(img_bgr, size, pad=114):
    """Top-left letterbox; returns (RGB float32 CHW blob 1x3xSxS in [0,1], r)."""
    h, w = img_bgr.shape[:2]
    r = min(size / w, size / h)
    nw, nh = max(1, int(round(w * r))), max(1, int(round(h * r)))
    canvas = np.full((size, size, 3), pad, np.uint8)
    canvas[:nh, :nw] = cv2.resize(img_bgr, (nw, nh), interpolation=cv2.INTER_LINEAR)
    rgb = canvas[:, :, ::-1].astype(np.float32) / 255.0
    return np.ascontiguousarray(rgb.transpose(2, 0, 1)[None]), r


def postprocess(out, r, score_thr=0.01, iou=0.5, max_det=100):
    """out: (N, 4+C) decoded rows -> list of (x1,y1,x2,y2,score,cls) in original pixels."""
    boxes = out[:, :4] / r
    scores = out[:, 4:]
    dets = []
    for c in range(scores.shape[1]):
        s = scores[:, c]
        keep = np.nonzero(s > score_thr)[0]
        if not len(keep):
            continue
        b = boxes[keep]
        xywh = np.stack([b[:, 0], b[:, 1], b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]], 1)
        idx = cv2.dnn.NMSBoxes(xywh.tolist(), s[keep].tolist(), score_thr, iou)
        idx = np.array(idx).reshape(-1)
        for i in idx:
            dets.append((*b[i].tolist(), float(s[keep][i]), c))
    dets.sort(key=lambda d: -d[4])
    return dets[:max_det]


def tile_span(k, n, overlap, extent):
    """Tile k of n along a side of `extent` px, reaching overlap/2 of the side beyond its 1/n share
    on each side, clipped (as TileSpan in lib/src/detect/detector.cpp)."""
    a = int(np.floor((k / n - 0.5 * overlap) * extent))
    b = int(np.ceil(((k + 1) / n + 0.5 * overlap) * extent))
    return max(0, a), min(extent, b)


def weighted_box_fusion(boxes, scores, iou_thr):
    """Weighted boxes fusion, 'max' confidence (Solovyev et al. 2021), one class: candidates by
    decreasing score (stable) join the cluster whose fused box they overlap most when IoU >= iou_thr;
    fused box = score-weighted mean, score = the first member's (as WeightedBoxFusion in
    lib/src/detect/detector.cpp). Returns [(x1, y1, x2, y2, score)] by decreasing score."""
    order = np.argsort(-scores, kind="stable")
    fused, wsum, bsum, seed = [], [], [], []
    for i in order:
        if fused:
            ious = iou_matrix([boxes[i]], np.array(fused))[0]
            j = int(np.argmax(ious))
            if ious[j] >= iou_thr:
                wsum[j] += float(scores[i])
                bsum[j] = bsum[j] + float(scores[i]) * boxes[i].astype(np.float64)
                fused[j] = bsum[j] / wsum[j]
                continue
        fused.append(boxes[i].astype(np.float64))
        wsum.append(float(scores[i]))
        bsum.append(float(scores[i]) * boxes[i].astype(np.float64))
        seed.append(float(scores[i]))
    return [(*f.tolist(), s) for f, s in zip(fused, seed)]


def detect_tiled(net, img, size, score_thr=0.01, tiles=1, overlap=0.15, tile_classes=(1,),
                 iou=0.5, max_det=100, merge="fusion", fusion_iou=0.45):
    """Full-image pass plus tiles x tiles overlapping tiles (tile passes keep only tile_classes);
    the candidates of all passes, in original pixels, go through one class-aware NMS, or, with
    merge="fusion", the tile classes through weighted_box_fusion and the others through NMS
    (the C++ Detector with DetectorOptions::tiles_per_side and tile_merge)."""
    H, W = img.shape[:2]
    views = [(img, 0, 0, None)]
    for ty in range(tiles if tiles > 1 else 0):
        for tx in range(tiles):
            xa, xb = tile_span(tx, tiles, overlap, W)
            ya, yb = tile_span(ty, tiles, overlap, H)
            if xb > xa and yb > ya:
                views.append((img[ya:yb, xa:xb], xa, ya, tile_classes))
    boxes, scores = [], []
    for view, ox, oy, keep_cls in views:
        blob, r = letterbox(view, size)
        net.setInput(blob, "images")
        out = net.forward("output")[0]
        s = out[:, 4:].copy()
        if keep_cls is not None:
            mask = np.zeros(s.shape[1], bool)
            mask[list(keep_cls)] = True
            s[:, ~mask] = 0
        boxes.append(out[:, :4] / r + np.array([ox, oy, ox, oy], np.float32))
        scores.append(s)
    boxes, scores = np.concatenate(boxes), np.concatenate(scores)
    if merge == "nms" or tiles <= 1:
        return postprocess(np.concatenate([boxes, scores], 1), 1.0, score_thr, iou, max_det)
    nms_scores = scores.copy()
    nms_scores[:, list(tile_classes)] = 0
    dets = postprocess(np.concatenate([boxes, nms_scores], 1), 1.0, score_thr, iou, max_det)
    for c in tile_classes:
        keep = np.nonzero(scores[:, c] > score_thr)[0]
        dets += [(*d, c) for d in weighted_box_fusion(boxes[keep], scores[keep, c], fusion_iou)]
    dets.sort(key=lambda d: -d[4])
    return dets[:max_det]


def iou_matrix(a, b):
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), 2)
    aa = np.prod(a[:, 2:] - a[:, :2], 1)
    bb = np.prod(b[:, 2:] - b[:, :2], 1)
    return inter / np.maximum(aa[:, None] + bb[None] - inter, 1e-9)


def voc_ap(rec, prec):
    mrec = np.concatenate([[0.0], rec, [1.0]])
    mpre = np.concatenate([[0.0], prec, [0.0]])
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    i = np.nonzero(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[i + 1] - mrec[i]) * mpre[i + 1]))


def evaluate(all_dets, gts, ncls=4, iou_thr=0.5):
    """all_dets: per image list of (x1,y1,x2,y2,s,c); gts: per image (boxes, cls).
    Returns dict with per-class AP, mAP, handle recognition rate."""
    aps = {}
    for c in range(ncls):
        recs = []
        npos = 0
        for i, (dets, (gb, gc)) in enumerate(zip(all_dets, gts)):
            g = gb[gc == c]
            npos += len(g)
            for d in dets:
                if d[5] == c:
                    recs.append((d[4], i, d[:4]))
        recs.sort(key=lambda t: -t[0])
        used = {}
        tp = np.zeros(len(recs))
        for k, (s, i, box) in enumerate(recs):
            gb, gc = gts[i]
            g = gb[gc == c]
            if not len(g):
                continue
            ious = iou_matrix([box], g)[0]
            j = int(np.argmax(ious))
            u = used.setdefault(i, np.zeros(len(g), bool))
            if ious[j] >= iou_thr and not u[j]:
                tp[k] = 1
                u[j] = True
        fp = 1 - tp
        if npos == 0:
            aps[CLASSES[c]] = float("nan")
            continue
        ctp, cfp = np.cumsum(tp), np.cumsum(fp)
        rec = ctp / npos
        prec = ctp / np.maximum(ctp + cfp, 1e-9)
        aps[CLASSES[c]] = voc_ap(rec, prec)
    valid = [v for v in aps.values() if v == v]
    # recognition rate (handle = class 1)
    n_img = hit = 0
    for dets, (gb, gc) in zip(all_dets, gts):
        g = gb[gc == 1]
        if not len(g):
            continue
        n_img += 1
        hd = [d for d in dets if d[5] == 1]
        if hd:
            best = max(hd, key=lambda d: d[4])
            if iou_matrix([best[:4]], g).max() > 0.5:
                hit += 1
    return {"ap50": aps, "map50": float(np.mean(valid)) if valid else 0.0,
            "recognition_rate": hit / max(n_img, 1), "images_with_handle": n_img,
            "images": len(gts)}


def run_cv2(model, split, size, score_thr=0.01, threads=2, time_runs=50, tiles=1, merge="fusion"):
    cv2.setNumThreads(threads)
    net = cv2.dnn.readNetFromONNX(model)
    data = load_split(split)
    dets, gts = [], []
    for ip, gb, gc in data:
        img = cv2.imread(ip)
        if tiles > 1:
            dets.append(detect_tiled(net, img, size, score_thr, tiles, merge=merge))
        else:
            blob, r = letterbox(img, size)
            net.setInput(blob, "images")
            out = net.forward("output")[0]
            dets.append(postprocess(out, r, score_thr))
        gts.append((gb, gc))
    res = evaluate(dets, gts)
    res["tiles_per_side"] = tiles
    res["tile_merge"] = merge if tiles > 1 else None
    # timing: net.forward only, on the first image's blob, after 5 warm-up runs
    blob, _ = letterbox(cv2.imread(data[0][0]), size)
    for _ in range(5):
        net.setInput(blob, "images")
        net.forward("output")
    ts = []
    for _ in range(time_runs):
        t0 = time.perf_counter()
        net.setInput(blob, "images")
        net.forward("output")
        ts.append((time.perf_counter() - t0) * 1000)
    res["ms_median_cv2_dnn"] = statistics.median(ts)
    res["timing"] = {"runs": time_runs, "threads": threads, "input_size": size,
                     "what": "net.setInput+forward, OpenCV %s" % cv2.__version__}
    res["split"] = split
    res["score_threshold"] = score_thr
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=os.path.join(HERE, "..", "handle_detector.onnx"))
    ap.add_argument("--split", default="test")
    ap.add_argument("--size", type=int, default=0, help="input size (default from sidecar json)")
    ap.add_argument("--score", type=float, default=0.01)
    ap.add_argument("--json", default=None, help="write the result here")
    ap.add_argument("--tile-merge", default="fusion", choices=["fusion", "nms"],
                    help="how the tiles' handle boxes join the full pass: weighted boxes fusion or NMS")
    ap.add_argument("--tiles", type=int, default=1,
                    help="also detect handles in TILES x TILES overlapping tiles (1 = full image only)")
    a = ap.parse_args()
    size = a.size
    if not size:
        side = os.path.splitext(a.model)[0] + ".json"
        size = json.load(open(side))["input_size"] if os.path.exists(side) else 416
    res = run_cv2(a.model, a.split, size, a.score, tiles=a.tiles, merge=a.tile_merge)
    print(json.dumps(res, indent=1))
    if a.json:
        json.dump(res, open(a.json, "w"), indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
