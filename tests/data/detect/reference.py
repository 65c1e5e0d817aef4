#!/usr/bin/python3
"""Independent Python reference for the C++ detector (tests/detect/detector_test.cpp).

  /usr/bin/python3 tests/data/detect/reference.py      # writes expected.json beside it

For each case: top-left letterbox (numpy + cv2.resize, as models/tools/eval_ap.py), forward pass
through the *PyTorch* module that make_test_models.py exported (not OpenCV; cv2.dnn is run too and
must agree to 1e-4), decoding of the layout, per-class greedy NMS written here in numpy, mapping to
original pixels, clipping. Asserts that no score sits within 1e-4 of a threshold and no compared
IoU within 1e-4 of the NMS threshold, so the C++ comparison cannot flip on rounding.
"""
import json
import os
import sys

import cv2
import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import make_test_models as mtm  # noqa: E402

MARGIN = 1e-4


def load_bgr(path):
    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if img.dtype == np.uint16:
        img = np.clip(np.rint(img / 257.0), 0, 255).astype(np.uint8)  # as cv::Mat::convertTo(CV_8U, 1/257)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    return img


def letterbox(img, size, pad=114):
    h, w = img.shape[:2]
    r = min(size / w, size / h)
    nw, nh = max(1, int(round(w * r))), max(1, int(round(h * r)))
    canvas = np.full((size, size, 3), pad, np.uint8)
    canvas[:nh, :nw] = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_LINEAR)
    blob = (canvas[:, :, ::-1].astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
    return np.ascontiguousarray(blob), r


def decode(out, layout):
    """-> boxes (N, 4) x1 y1 x2 y2 letterbox px, scores (N, C)."""
    out = out[0].astype(np.float64)
    if layout == "yolov8":
        out = out.T
    if layout == "ajar":
        return out[:, :4], out[:, 4:]
    cx, cy, w, h = out[:, 0], out[:, 1], out[:, 2], out[:, 3]
    boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], 1)
    if layout == "yolov5":
        return boxes, out[:, 4:5] * out[:, 5:]
    return boxes, out[:, 4:]


def iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def nms(boxes, scores, thr):
    order = sorted(range(len(scores)), key=lambda i: -scores[i])
    keep = []
    for i in order:
        ok = True
        for k in keep:
            v = iou(boxes[i], boxes[k])
            assert abs(v - thr) > MARGIN, f"IoU {v} too close to the NMS threshold {thr}"
            if v > thr:
                ok = False
                break
        if ok:
            keep.append(i)
    return keep


def run_case(case):
    img = load_bgr(os.path.join(HERE, case["image"]))
    h, w = img.shape[:2]
    blob, r = letterbox(img, mtm.S)
    layout = case["layout"]
    model = mtm.TinyDetector(layout).eval()
    with torch.no_grad():
        out_torch = model(torch.from_numpy(blob)).numpy()
    net = cv2.dnn.readNetFromONNX(os.path.join(HERE, case["model"]))
    net.setInput(blob)
    out_cv = net.forward()
    assert out_cv.shape == out_torch.shape, (out_cv.shape, out_torch.shape)
    assert np.abs(out_cv - out_torch).max() < 1e-4, np.abs(out_cv - out_torch).max()
    boxes, scores = decode(out_torch, layout)
    o = case["options"]
    thr = o["score_threshold"]
    gap = np.abs(scores - thr).min()
    assert gap > MARGIN, f"{case['name']}: a score is {gap} from the threshold {thr}; pick another"
    classes = [c for c in range(len(mtm.CLASSES)) if not o["classes"] or mtm.CLASSES[c] in o["classes"]]
    cand = [(i, c) for c in classes for i in range(len(boxes)) if scores[i, c] > thr]
    dets = []
    groups = [[(i, c) for (i, c) in cand if c == cc] for cc in classes] if o["class_aware"] else [cand]
    for g in groups:
        keep = nms([boxes[i] for i, _ in g], [scores[i, c] for i, c in g], o["nms_iou"])
        dets += [g[k] for k in keep]
    dets.sort(key=lambda ic: -scores[ic[0], ic[1]])
    result = []
    for i, c in dets:
        x1, y1, x2, y2 = boxes[i] / r
        x1, x2 = np.clip([x1, x2], 0, w)
        y1, y2 = np.clip([y1, y2], 0, h)
        if x2 <= x1 or y2 <= y1:
            continue
        result.append({"class": mtm.CLASSES[c], "score": float(scores[i, c]),
                       "box": [float(x1), float(y1), float(x2 - x1), float(y2 - y1)]})
    result = result[:o["max_detections"]]
    return dict(case, width=w, height=h, input_size=mtm.S, scale=r, candidates=len(cand), detections=result)


def opts(**kw):
    o = {"score_threshold": 0.25, "nms_iou": 0.5, "class_aware": True, "max_detections": 100, "classes": []}
    o.update(kw)
    return o


CASES = [
    {"name": "ajar_default", "model": "tiny_ajar.onnx", "layout": "ajar", "image": "scene.png", "options": opts()},
    {"name": "yolov5_default", "model": "tiny_yolov5.onnx", "layout": "yolov5", "image": "scene.png", "options": opts()},
    {"name": "yolov8_default", "model": "tiny_yolov8.onnx", "layout": "yolov8", "image": "scene.png", "options": opts()},
    {"name": "ajar_handle_only", "model": "tiny_ajar.onnx", "layout": "ajar", "image": "scene.png",
     "options": opts(score_threshold=0.1, classes=["handle"])},
    {"name": "ajar_class_agnostic", "model": "tiny_ajar.onnx", "layout": "ajar", "image": "scene.png",
     "options": opts(class_aware=False)},
    {"name": "ajar_low_threshold_loose_nms", "model": "tiny_ajar.onnx", "layout": "ajar", "image": "scene.png",
     "options": opts(score_threshold=0.03, nms_iou=0.65)},
    {"name": "ajar_grey", "model": "tiny_ajar.onnx", "layout": "ajar", "image": "scene_grey.png",
     "options": opts(score_threshold=0.02)},
    {"name": "ajar_16bit", "model": "tiny_ajar.onnx", "layout": "ajar", "image": "scene_16bit.png", "options": opts()},
    {"name": "yolov8_top3", "model": "tiny_yolov8.onnx", "layout": "yolov8", "image": "scene.png",
     "options": opts(score_threshold=0.1, max_detections=3)},
    {"name": "yolov5_strict", "model": "tiny_yolov5.onnx", "layout": "yolov5", "image": "scene.png",
     "options": opts(score_threshold=0.6, nms_iou=0.3)},
    {"name": "ajar_dynamic_sidecar_size", "model": "ajar_dynamic.onnx", "layout": "ajar", "image": "scene.png",
     "options": opts()},
]


def main():
    results = [run_case(c) for c in CASES]
    for r in results:
        print(f"{r['name']:32s} candidates {r['candidates']:3d} detections {len(r['detections'])}")
    with open(os.path.join(HERE, "expected.json"), "w") as f:
        json.dump({"generator": "tests/data/detect/reference.py", "cases": results}, f, indent=1)


if __name__ == "__main__":
    main()
