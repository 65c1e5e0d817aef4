#!/usr/bin/python3
"""Check an exported detector: onnx checker, opset, no ConstantOfShape, and OpenCV dnn vs
PyTorch on the same input (max abs diff must be < 1e-3).

  /usr/bin/python3 models/tools/check_onnx.py --ckpt $AJAR_CACHE/train/best_ema.pt
        [--model models/handle_detector.onnx] [--image IMG]

The PyTorch reference is rebuilt from the converted NanoDet plus the trained state dict (--ckpt,
kept outside the repo by train.py) and wrapped exactly as exported; the input size is read from
the ONNX input.
"""
import argparse
import json
import os
import sys

import cv2
import numpy as np
import onnx

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def onnx_checks(path):
    m = onnx.load(path)
    onnx.checker.check_model(m)
    ops = sorted({n.op_type for n in m.graph.node})
    opset = max(o.version for o in m.opset_import if o.domain in ("", "ai.onnx"))
    ins = [(i.name, [d.dim_value for d in i.type.tensor_type.shape.dim]) for i in m.graph.input]
    outs = [(o.name, [d.dim_value for d in o.type.tensor_type.shape.dim]) for o in m.graph.output]
    return {"opset": opset, "ops": ops, "inputs": ins, "outputs": outs,
            "has_ConstantOfShape": "ConstantOfShape" in ops,
            "size_mb": os.path.getsize(path) / 2 ** 20}


def compare(path, torch_fn, blob):
    net = cv2.dnn.readNetFromONNX(path)
    net.setInput(blob, "images")
    a = net.forward("output")
    b = torch_fn(blob)
    return float(np.abs(a - b).max()), a.shape


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=os.path.join(HERE, "..", "handle_detector.onnx"))
    ap.add_argument("--ckpt", required=True, help="state dict of AjarNanoDet")
    ap.add_argument("--image", default=None)
    a = ap.parse_args()
    import torch
    from ajar_model import AjarNanoDet, ExportWrapper
    from eval_ap import letterbox
    torch.set_num_threads(2)
    info = onnx_checks(a.model)
    size = info["inputs"][0][1][2]
    model = AjarNanoDet()
    model.load_state_dict(torch.load(a.ckpt, map_location="cpu"))
    w = ExportWrapper(model, size).eval()
    img = cv2.imread(a.image) if a.image else \
        np.random.RandomState(0).randint(0, 255, (480, 640, 3)).astype(np.uint8)
    blob, _ = letterbox(img, size)

    def tf(x):
        with torch.no_grad():
            return w(torch.from_numpy(x)).numpy()

    diff, shape = compare(a.model, tf, blob)
    info["cv2_vs_torch_max_abs_diff"] = diff
    info["output_shape"] = list(shape)
    print(json.dumps(info, indent=1))
    ok = diff < 1e-3 and info["opset"] <= 12 and not info["has_ConstantOfShape"]
    print("CHECK", "OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
