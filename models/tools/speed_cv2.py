#!/usr/bin/env python3
"""Forward-time comparison of ONNX detectors through OpenCV dnn, in one process.

Loads every model given, letterboxes one DoorDetect val image to each model's input size (read
from the ONNX input shape) and times `net.setInput + net.forward` round-robin (model A, B, C, A,
B, C, ...), so a change of machine load hits all models alike. Prints per model the median, the
quartiles and the ratio of the median to the first model's (the baseline), plus the load average
before and after. Medians only; this is a measurement tool, not a test.

  /usr/bin/python3 models/tools/speed_cv2.py OLD.onnx NEW.onnx [--runs 60] [--threads 2] [--json F]
"""
import argparse
import json
import os
import statistics
import sys
import time

import cv2
import numpy as np
import onnx

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import eval_ap  # noqa: E402


def input_size(path):
    dims = onnx.load(path, load_external_data=False).graph.input[0].type.tensor_type.shape.dim
    return int(dims[2].dim_value)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("models", nargs="+")
    ap.add_argument("--runs", type=int, default=60, help="timed runs per model (after 5 warm-ups)")
    ap.add_argument("--threads", type=int, default=2, help="cv2.setNumThreads")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    cv2.setNumThreads(a.threads)
    img = cv2.imread(eval_ap.load_split("val")[0][0])
    nets = []
    for p in a.models:
        s = input_size(p)
        net = cv2.dnn.readNetFromONNX(p)
        blob, _ = eval_ap.letterbox(img, s)
        for _ in range(5):
            net.setInput(blob, "images")
            net.forward("output")
        nets.append((p, s, net, blob, []))
    load0 = open("/proc/loadavg").read().split()[:3]
    for _ in range(a.runs):
        for p, s, net, blob, ts in nets:
            t0 = time.perf_counter()
            net.setInput(blob, "images")
            net.forward("output")
            ts.append((time.perf_counter() - t0) * 1000)
    load1 = open("/proc/loadavg").read().split()[:3]
    base = statistics.median(nets[0][4])
    rows = []
    for p, s, _, _, ts in nets:
        q = statistics.quantiles(ts, n=4)
        med = statistics.median(ts)
        rows.append({"model": p, "input_size": s, "median_ms": med, "q1_ms": q[0], "q3_ms": q[2],
                     "ratio_to_first": med / base, "runs": len(ts)})
        print(f"{p}  {s} px  median {med:.1f} ms  (q1 {q[0]:.1f}, q3 {q[2]:.1f})  x{med / base:.2f} vs first")
    print(f"load average before {' '.join(load0)}, after {' '.join(load1)}; OpenCV {cv2.__version__}, "
          f"{a.threads} threads, round-robin, {a.runs} runs each")
    if a.json:
        json.dump({"rows": rows, "load_before": load0, "load_after": load1, "threads": a.threads,
                   "opencv": cv2.__version__, "what": "net.setInput+forward, round-robin"},
                  open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
