#!/usr/bin/python3
"""Recover the PyTorch detector from an exported ajar ONNX model (issue 31).

The training checkpoint (`$AJAR_CACHE/train/handle_detector_state.pt`) lives outside the
repository and is lost with the cache; the committed `handle_detector.onnx` holds the same
weights under the PyTorch parameter names (`m.<name>`, written by `ajar_model.export_onnx`). This
tool rebuilds `AjarNanoDet`, loads every parameter and buffer from the ONNX initialisers (each one
must be present with the same shape: no silent partial load), and checks the rebuilt network
against the ONNX file through OpenCV dnn on a real image (max abs diff < 1e-3, as check_onnx.py).

  /usr/bin/python3 models/tools/onnx_state.py --onnx models/handle_detector.onnx \
      --out $AJAR_CACHE/train/handle_detector_state.pt [--image IMG]

The state dict written is what `train.py --init` (fine-tuning, e.g. at another input size),
`train.py --export-only`, `quantize.py` and `train_rescorer.py` take.
"""
import argparse
import glob
import os
import sys

import numpy as np
import onnx
import torch
from onnx import numpy_helper

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def load_model_from_onnx(path):
    """-> AjarNanoDet with the ONNX file's weights (eval mode). Raises ValueError naming the first
    parameter that is missing or of another shape."""
    from ajar_model import AjarNanoDet
    m = onnx.load(path)
    inits = {i.name: numpy_helper.to_array(i) for i in m.graph.initializer}
    model = AjarNanoDet()
    seen = set()
    with torch.no_grad():
        # named_parameters()/named_buffers() list a shared module once (head3 aliases base.convs),
        # as the exporter does.
        for name, t in list(model.named_parameters()) + list(model.named_buffers()):
            if id(t) in seen:
                continue
            seen.add(id(t))
            key = "m." + name
            if key not in inits:
                raise ValueError(f"{path}: no initialiser '{key}' (not an ajar detector export?)")
            a = inits[key]
            if tuple(a.shape) != tuple(t.shape):
                raise ValueError(f"{path}: '{key}' has shape {a.shape}, the network expects {tuple(t.shape)}")
            t.copy_(torch.from_numpy(a.copy()))
    model.eval()
    return model


def input_size(path):
    m = onnx.load(path)
    return m.graph.input[0].type.tensor_type.shape.dim[2].dim_value


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--onnx", default=os.path.join(HERE, "..", "handle_detector.onnx"))
    ap.add_argument("--out", default=None, help="state dict (.pt) to write")
    ap.add_argument("--export", action="append", default=[], metavar="SIZE:PATH",
                    help="also export the recovered network at input SIZE to PATH (ONNX opset 11, with the "
                         ".names and .json sidecars), e.g. 640:models/handle_detector_640.onnx; repeatable")
    ap.add_argument("--image", default=None, help="check image (default: the first DoorDetect val image)")
    a = ap.parse_args()
    import cv2
    from ajar_model import ExportWrapper
    model = load_model_from_onnx(a.onnx)
    size = input_size(a.onnx)
    img_path = a.image or sorted(glob.glob(os.path.join(
        os.environ.get("DOORDETECT", "/work/shared/datasets/doordetect"), "val", "images", "*.jpg")))[0]
    img = cv2.imread(img_path)
    if img is None:
        sys.exit(f"{img_path}: cannot read the check image")
    r = min(size / img.shape[1], size / img.shape[0])
    canvas = np.full((size, size, 3), 114, np.uint8)
    rs = cv2.resize(img, (max(1, round(img.shape[1] * r)), max(1, round(img.shape[0] * r))))
    canvas[:rs.shape[0], :rs.shape[1]] = rs
    blob = cv2.dnn.blobFromImage(canvas, 1 / 255.0, swapRB=True)
    net = cv2.dnn.readNetFromONNX(a.onnx)
    net.setInput(blob, "images")
    ref = net.forward("output")
    with torch.no_grad():
        got = ExportWrapper(model, size).eval()(torch.from_numpy(blob)).numpy()
    diff = float(np.abs(ref - got).max())
    print(f"onnx_state: {a.onnx} ({size} px) -> PyTorch; max abs diff vs OpenCV dnn on {os.path.basename(img_path)}: {diff:.2e}")
    if not diff < 1e-3:
        sys.exit("onnx_state: the rebuilt network does not reproduce the ONNX output (limit 1e-3)")
    if a.out:
        os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
        torch.save(model.state_dict(), a.out)
        print(f"onnx_state: wrote {a.out}")
    import json
    import shutil
    from ajar_model import export_onnx
    stem_in = os.path.splitext(a.onnx)[0]
    for spec in a.export:
        s, path = spec.split(":", 1)
        export_onnx(model, int(s), path, opset=11)
        stem = os.path.splitext(path)[0]
        shutil.copy(stem_in + ".names", stem + ".names")
        side = json.load(open(stem_in + ".json"))
        side["input_size"] = int(s)
        json.dump(side, open(stem + ".json", "w"), indent=1)
        print(f"onnx_state: exported {path} at {s} px")


if __name__ == "__main__":
    main()
