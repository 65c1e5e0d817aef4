#!/usr/bin/python3
"""Tiny deterministic ONNX detectors, one per output layout the C++ detector decodes, plus the
test image. Run once; the outputs are committed (a few KB each):

  /usr/bin/python3 tests/data/detect/make_test_models.py   # then reference.py

The "network" has no learned weights: it average-pools the letterboxed RGB image at strides 8 and
16 (8x8 + 4x4 = 80 anchors for a 64 px input), and from each cell's mean colour (r, g, b) computes
  class logits  = 10 * (W_cls @ rgb + b_cls) + bias[anchor, class]  (red -> door, green -> handle,
                                                               blue -> cabinet_door, yellow -> fridge)
  box centre    = cell centre + stride * (0.5 (r - b), 0.5 (g - 0.5))
  box size      = stride * (3 + 2 r, 3 + 2 g)
so coloured blobs in the test image give a few clusters of overlapping boxes (NMS has work to do),
and the small fixed random bias makes every score distinct. Layouts (DESIGN 3.1):
  ajar   (1, N, 4+C): x1 y1 x2 y2 (letterboxed input px), C sigmoid class probabilities
  yolov5 (1, N, 5+C): cx cy w h, objectness, C class probabilities (score = obj * cls)
  yolov8 (1, 4+C, N): cx cy w h, C class probabilities
Input `images` 1x3x64x64, output `output`, opset 11. `ajar_dynamic.onnx` is the ajar model with
symbolic H/W (its input size comes from the .json sidecar).
"""
import json
import os

import cv2
import numpy as np
import torch
from torch import nn

HERE = os.path.dirname(os.path.abspath(__file__))
S = 64
STRIDES = (8, 16)
CLASSES = ["door", "handle", "cabinet_door", "refrigerator_door"]
W_CLS = torch.tensor([[1.0, -1.0, -1.0],   # door: red
                      [-1.0, 1.0, -1.0],   # handle: green
                      [-1.0, -1.0, 1.0],   # cabinet_door: blue
                      [1.0, 1.0, -1.0]])   # refrigerator_door: yellow
B_CLS = torch.tensor([0.0, 0.0, 0.0, -1.0])  # keeps grey background (0.5, 0.5, 0.5) below 0.01 for all


def n_anchors(size=S):
    return sum((size // s) ** 2 for s in STRIDES)


class TinyDetector(nn.Module):
    def __init__(self, layout, size=S):
        super().__init__()
        self.layout = layout
        c = len(CLASSES)
        g = torch.Generator().manual_seed(4)
        self.register_buffer("bias", (torch.rand(1, c, n_anchors(size), generator=g) - 0.5) * 0.6)
        self.register_buffer("obj_bias", (torch.rand(1, 1, n_anchors(size), generator=g) - 0.5) * 0.6)
        grids = []
        for s in STRIDES:
            n = size // s
            ys, xs = torch.meshgrid(torch.arange(n, dtype=torch.float32), torch.arange(n, dtype=torch.float32),
                                    indexing="ij")
            grids.append(torch.stack([(xs + 0.5) * s, (ys + 0.5) * s, torch.full_like(xs, float(s))]).reshape(1, 3, -1))
        self.register_buffer("grid", torch.cat(grids, 2))  # (1, 3, N): cx, cy, stride
        self.pools = nn.ModuleList([nn.AvgPool2d(s, s) for s in STRIDES])

    def forward(self, x):
        pooled = [p(x) for p in self.pools]
        rgb = torch.cat([q.reshape(1, 3, -1) for q in pooled], 2)  # (1, 3, N)
        logits = torch.cat([nn.functional.conv2d(q, W_CLS[:, :, None, None]).reshape(1, len(CLASSES), -1)
                            for q in pooled], 2)  # (1, C, N) = W_cls @ rgb per anchor
        r, g, b = rgb[:, 0:1], rgb[:, 1:2], rgb[:, 2:3]
        stride = self.grid[:, 2:3]
        cx = self.grid[:, 0:1] + stride * 0.5 * (r - b)
        cy = self.grid[:, 1:2] + stride * 0.5 * (g - 0.5)
        w = stride * (3.0 + 2.0 * r)
        h = stride * (3.0 + 2.0 * g)
        cls = torch.sigmoid(10.0 * (logits + B_CLS[None, :, None]) + self.bias)  # (1, C, N)
        if self.layout == "ajar":
            out = torch.cat([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2, cls], 1).permute(0, 2, 1)
        elif self.layout == "yolov5":
            obj = torch.sigmoid(4.0 * (r + g + b) - 2.0 + self.obj_bias)
            out = torch.cat([cx, cy, w, h, obj, cls], 1).permute(0, 2, 1)
        elif self.layout == "yolov8":
            out = torch.cat([cx, cy, w, h, cls], 1)
        else:
            raise ValueError(self.layout)
        return out.contiguous()


def export(layout, path, dynamic=False):
    model = TinyDetector(layout).eval()
    dummy = torch.rand(1, 3, S, S)
    axes = {"images": {2: "height", 3: "width"}} if dynamic else None
    torch.onnx.export(model, dummy, path, opset_version=11, input_names=["images"], output_names=["output"],
                      dynamic_axes=axes, do_constant_folding=True)
    print(f"{path}: {os.path.getsize(path)} bytes")


def make_image(path):
    """120x80 grey scene with coloured blocks (non-square: exercises the letterbox)."""
    img = np.full((80, 120, 3), 128, np.uint8)  # BGR
    cv2.rectangle(img, (8, 6), (40, 70), (30, 30, 220), -1)       # red: door
    cv2.rectangle(img, (52, 30), (70, 42), (40, 220, 40), -1)     # green: handle
    cv2.rectangle(img, (80, 8), (112, 36), (220, 40, 40), -1)     # blue: cabinet door
    cv2.rectangle(img, (84, 48), (114, 76), (30, 220, 220), -1)   # yellow: refrigerator door
    cv2.imwrite(path, img)
    cv2.imwrite(os.path.join(os.path.dirname(path), "scene_grey.png"), cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
    img16 = img.astype(np.uint16) * 257
    cv2.imwrite(os.path.join(os.path.dirname(path), "scene_16bit.png"), img16)


def main():
    torch.manual_seed(0)
    make_image(os.path.join(HERE, "scene.png"))
    for layout in ("ajar", "yolov5", "yolov8"):
        export(layout, os.path.join(HERE, f"tiny_{layout}.onnx"))
        with open(os.path.join(HERE, f"tiny_{layout}.names"), "w") as f:
            f.write("\n".join(CLASSES) + "\n")
    export("ajar", os.path.join(HERE, "ajar_dynamic.onnx"), dynamic=True)
    with open(os.path.join(HERE, "ajar_dynamic.json"), "w") as f:
        json.dump({"input_size": S, "layout": "ajar", "classes": CLASSES}, f, indent=1)


if __name__ == "__main__":
    main()
