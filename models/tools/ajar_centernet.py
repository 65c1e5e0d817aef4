"""The ajar detector on the converted COCO MobileNetV3 CenterNet (tfjs_centernet.py): backbone
and the stride-4 head as converted, a new 4-class score conv, and the ONNX export wrapper with
the same contract as ajar_model.py (input RGB in [0, 1], output (1, N, 4 + C) boxes + scores).

One output level at stride 4 (128 x 128 locations at 512 px): a 15 px handle spans about four
locations, against two of NanoDet's finest (stride 8) level."""
import math

import torch
import torch.nn as nn

import ajar_model
from tfjs_centernet import BOX_SCALE, OUT_CLS, OUT_WH, STRIDE, build
from tfjs_nanodet import COCO

CLASSES = ["door", "handle", "cabinet_door", "refrigerator_door"]


class AjarCenterNet(nn.Module):
    """Input: RGB in [0, 1], NCHW (the graph's x255 is folded into its first conv, exactly:
    the conv is linear and its zero padding is unchanged by the scale).
    forward -> [(cls_logits (B,C,H/4,W/4), wh_raw (B,4,H/4,W/4))]: one level, distances
    BOX_SCALE * wh_raw (left, top, right, bottom) around the anchor (4 x, 4 y)."""

    strides = (STRIDE,)

    def __init__(self, cache=None, num_classes=4, prior=0.01):
        super().__init__()
        base, _, _ = build(cache, verbose=True)
        self.base = base
        self.nc = num_classes
        first = base.steps[0][3][0]
        with torch.no_grad():
            base.convs[first].weight.mul_(255.0)
        self.first_conv = first
        key = base.keyof[OUT_CLS]
        old = base.convs[key]
        cls = nn.Conv2d(old.in_channels, num_classes, 1)
        with torch.no_grad():
            nn.init.normal_(cls.weight, std=0.01)
            cls.bias.fill_(-math.log((1 - prior) / prior))
            if num_classes == 4:  # refrigerator_door <- COCO refrigerator
                ref = COCO.index("refrigerator")
                cls.weight[3].copy_(old.weight[ref])
                cls.bias[3] = old.bias[ref]
        base.convs[key] = cls
        self.cls_key = key
        self.wh_key = base.keyof[OUT_WH]

    def forward(self, x):
        c, wh = self.base.run(x)
        return [(c, wh)]


def make_points(size, device="cpu"):
    """Anchors (4 x, 4 y) of the stride-4 grid (the graph's own decoding) and their strides."""
    n = int(math.ceil(size / STRIDE))
    ys, xs = torch.meshgrid(torch.arange(n, device=device), torch.arange(n, device=device),
                            indexing="ij")
    p = torch.stack([xs.reshape(-1), ys.reshape(-1)], 1).float().mul(STRIDE)
    return p, torch.full((p.shape[0],), float(STRIDE), device=device)


def flatten_outputs(outs):
    """-> cls (B,N,C), wh (B,N,4), row-major locations."""
    (c, wh), = outs
    return c.flatten(2).permute(0, 2, 1), wh.flatten(2).permute(0, 2, 1)


def decode(wh, points):
    d = BOX_SCALE * wh
    return torch.cat([points[None] - d[..., :2], points[None] + d[..., 2:]], -1)


class ExportWrapper(nn.Module):
    """ajar ONNX contract: `images` 1x3xSxS RGB [0,1] -> `output` (1, N, 4 + C)."""

    def __init__(self, model, size):
        super().__init__()
        self.m = model
        pts, _ = make_points(size)
        self.n = pts.shape[0]
        self.register_buffer("centre4", torch.cat([pts, pts], 1)[None])
        # full (1, N, 4) constant: OpenCV 4.6 does not broadcast a (1, 1, 4) Mul operand here
        self.register_buffer("scale4", torch.tensor([[[-BOX_SCALE, -BOX_SCALE, BOX_SCALE, BOX_SCALE]]]).expand(1, self.n, 4).contiguous())

    def forward(self, x):
        (c, wh), = self.m(x)
        nc = self.m.nc
        c = c.reshape(1, nc, self.n).permute(0, 2, 1)
        wh = wh.reshape(1, 4, self.n).permute(0, 2, 1)
        return torch.cat([self.centre4 + wh * self.scale4, torch.sigmoid(c)], 2)


def export_onnx(model, size, path, opset=11):
    return ajar_model.export_onnx(model, size, path, opset, wrapper=ExportWrapper)



def main():
    """Export the converted model with the new (untrained) score conv at several input sizes and
    compare OpenCV dnn with PyTorch on random input: the speed measurement of the model card."""
    import argparse
    import os

    import cv2
    import numpy as np
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--out", required=True, help="folder for cn_<size>.onnx")
    ap.add_argument("--sizes", default="512,416,384")
    a = ap.parse_args()
    torch.set_num_threads(2)
    os.makedirs(a.out, exist_ok=True)
    m = AjarCenterNet().eval()
    for s in (int(v) for v in a.sizes.split(",")):
        path = os.path.join(a.out, f"cn_{s}.onnx")
        w = export_onnx(m, s, path)
        x = np.random.default_rng(s).random((1, 3, s, s), dtype=np.float32)
        net = cv2.dnn.readNetFromONNX(path)
        net.setInput(x)
        o = net.forward()
        with torch.no_grad():
            t = w(torch.from_numpy(x)).numpy()
        print(f"{path}: output {o.shape}, OpenCV dnn vs PyTorch max abs diff: scores "
              f"{np.abs(o[..., 4:] - t[..., 4:]).max():.2e}, boxes {np.abs(o[..., :4] - t[..., :4]).max():.2e} px")


if __name__ == "__main__":
    main()
