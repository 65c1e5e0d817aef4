"""The ajar door/handle detector: converted COCO NanoDet (backbone + PAN + the per-level 3x3
head convs) with new 4-class GFL heads, and the ONNX export wrapper (ajar contract)."""
import math

import torch
import torch.nn as nn
import torch.nn.functional as F

from tfjs_nanodet import MEAN_BGR, STD_BGR, STRIDES, REG_MAX, COCO, build

CLASSES = ["door", "handle", "cabinet_door", "refrigerator_door"]


class AjarNanoDet(nn.Module):
    """Input: RGB in [0,1], NCHW. The BGR mean/std normalisation of NanoDet is a fixed 1x1 conv
    (channel flip + affine) at the start, so training and the exported graph see the same input."""

    def __init__(self, cache=None, num_classes=4, prior=0.01):
        super().__init__()
        base, info, _, _ = build(cache, verbose=True)
        self.nc = num_classes
        self.base = base
        # fixed input normalisation: x_bgr_norm[c] = (255 * x_rgb[2-c] - mean[c]) / std[c]
        self.norm = nn.Conv2d(3, 3, 1, bias=True)
        with torch.no_grad():
            w = torch.zeros(3, 3, 1, 1)
            b = torch.zeros(3)
            for c in range(3):
                w[c, 2 - c, 0, 0] = 255.0 / STD_BGR[c]
                b[c] = -MEAN_BGR[c] / STD_BGR[c]
            self.norm.weight.copy_(w)
            self.norm.bias.copy_(b)
        for p in self.norm.parameters():
            p.requires_grad_(False)
        # per level: pretrained 3x3 conv (+LeakyReLU) then new 1x1 convs: cls (C) and reg (4x11)
        self.head3 = nn.ModuleList()
        self.cls = nn.ModuleList()
        self.reg = nn.ModuleList()
        ref = COCO.index("refrigerator")
        for keys in info["head_conv_keys"]:
            k3, k1 = keys
            self.head3.append(base.convs[k3])
            old = base.convs[k1]  # 128 -> 80 + 44
            cls = nn.Conv2d(old.in_channels, num_classes, 1)
            reg = nn.Conv2d(old.in_channels, 4 * (REG_MAX + 1), 1)
            with torch.no_grad():
                nn.init.normal_(cls.weight, std=0.01)
                cls.bias.fill_(-math.log((1 - prior) / prior))
                if num_classes == 4:  # refrigerator_door <- COCO refrigerator
                    cls.weight[3].copy_(old.weight[ref])
                    cls.bias[3] = old.bias[ref]
                reg.weight.copy_(old.weight[80:])
                reg.bias.copy_(old.bias[80:])
            self.cls.append(cls)
            self.reg.append(reg)
        # drop the COCO 1x1 convs from the base (not used any more)
        for keys in info["head_conv_keys"]:
            del base.convs[keys[1]]

    def forward(self, x):
        """Returns per level (cls_logits (B,C,H,W), reg_logits (B,44,H,W))."""
        feats = self.base.features(self.norm(x))
        outs = []
        for f, h3, c, r in zip(feats, self.head3, self.cls, self.reg):
            y = F.leaky_relu(h3(f), 0.1)
            outs.append((c(y), r(y)))
        return outs


def make_points(size, device="cpu"):
    """Anchor centres ((i+0.5)*stride) and strides for a square input of `size`."""
    pts, strides = [], []
    for s in STRIDES:
        n = int(math.ceil(size / s))
        ys, xs = torch.meshgrid(torch.arange(n, device=device), torch.arange(n, device=device),
                                indexing="ij")
        p = torch.stack([xs.reshape(-1), ys.reshape(-1)], 1).float().add(0.5).mul(s)
        pts.append(p)
        strides.append(torch.full((p.shape[0],), float(s), device=device))
    return torch.cat(pts), torch.cat(strides)


def flatten_outputs(outs):
    """-> cls (B,N,C), reg (B,N,4,11) with level order P3,P4,P5 and row-major locations."""
    cls, reg = [], []
    for c, r in outs:
        b = c.shape[0]
        cls.append(c.flatten(2).permute(0, 2, 1))
        reg.append(r.flatten(2).permute(0, 2, 1).reshape(b, -1, 4, REG_MAX + 1))
    return torch.cat(cls, 1), torch.cat(reg, 1)


def decode(reg, points, strides):
    """reg (B,N,4,11) logits -> boxes (B,N,4) x1y1x2y2."""
    proj = torch.arange(REG_MAX + 1, dtype=reg.dtype, device=reg.device)
    d = (F.softmax(reg, -1) * proj).sum(-1) * strides[None, :, None]
    return torch.cat([points[None] - d[..., :2], points[None] + d[..., 2:]], -1)


class ExportWrapper(nn.Module):
    """ajar ONNX contract: input `images` 1x3xSxS RGB [0,1] -> output (1, N, 4 + C):
    x1,y1,x2,y2 (letterboxed input pixels) + sigmoid class probabilities. Only constant shapes."""

    def __init__(self, model, size):
        super().__init__()
        self.m = model
        self.size = size
        pts, strides = make_points(size)
        self.n = pts.shape[0]
        # boxes = centre4 + dist4 * sign  (dist = integral * stride)
        self.register_buffer("centre4", torch.cat([pts, pts], 1)[None])  # (1,N,4)
        self.register_buffer("scale4", (strides[:, None] * torch.tensor([[-1.0, -1.0, 1.0, 1.0]]))[None])
        self.register_buffer("proj", torch.arange(REG_MAX + 1, dtype=torch.float32).reshape(REG_MAX + 1, 1))
        self.hw = [int(math.ceil(size / s)) ** 2 for s in STRIDES]

    def forward(self, x):
        outs = self.m(x)
        nc = self.m.nc
        cls = torch.cat([c.reshape(1, nc, hw) for (c, _), hw in zip(outs, self.hw)], 2)  # (1,C,N)
        reg = torch.cat([r.reshape(1, 4 * (REG_MAX + 1), hw) for (_, r), hw in zip(outs, self.hw)], 2)
        reg = reg.permute(0, 2, 1).reshape(1, self.n * 4, REG_MAX + 1)
        dist = torch.matmul(F.softmax(reg, 2), self.proj).reshape(1, self.n, 4)
        boxes = self.centre4 + dist * self.scale4
        scores = torch.sigmoid(cls).permute(0, 2, 1)
        return torch.cat([boxes, scores], 2)


def export_onnx(model, size, path, opset=11, wrapper=None):
    """Exports `wrapper(model, size)` (default: ExportWrapper) to ONNX with the ajar contract's
    names; returns the wrapper (the PyTorch reference of the exported graph)."""
    w = (wrapper or ExportWrapper)(model, size).eval()
    x = torch.zeros(1, 3, size, size)
    with torch.no_grad():
        torch.onnx.export(w, x, path, opset_version=opset, input_names=["images"],
                          output_names=["output"], do_constant_folding=True)
    return w
