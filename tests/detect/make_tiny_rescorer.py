#!/usr/bin/python3
"""Tiny deterministic re-scorer for the detector tests (DetectorOptions::rescorer_path): its
"probability" is the mean red value (pixel / 255) of the 16 x 16 RGB crop, so a test can predict
it from the image alone. Writes tests/detect/data/tiny_rescorer.onnx (opset 11, input `crops`
N x 3 x 16 x 16, output `prob` N x 1) and its sidecar tiny_rescorer.json, and tiny_rescorer_ramp.onnx
(RampRed, sidecar with flip_average) for the mirrored-crop average. Run once; all are committed:

  /usr/bin/python3 tests/detect/make_tiny_rescorer.py
"""
import json
import os

import torch
from torch import nn

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")
S = 16


class MeanRed(nn.Module):
    def __init__(self):
        super().__init__()
        self.pick = nn.Conv2d(3, 1, 1, bias=False)
        with torch.no_grad():
            self.pick.weight[:] = torch.tensor([1.0, 0.0, 0.0]).reshape(1, 3, 1, 1)  # RGB input: R (a BGR mix-up reads B)
        self.pool = nn.AvgPool2d(S)

    def forward(self, x):
        return torch.flatten(self.pool(self.pick(x)), 1)


class RampRed(nn.Module):
    """mean over the crop of R(x, y) * x / (S - 1): on a crop and its mirror the two sum to mean R, so
    with flip_average the re-scorer's p is exactly mean R / 2."""

    def __init__(self):
        super().__init__()
        self.row = nn.Conv2d(3, 1, (1, S), bias=False)  # one output per row: sum_x R * ramp(x) / S
        with torch.no_grad():
            self.row.weight.zero_()
            self.row.weight[0, 0, 0, :] = torch.arange(S, dtype=torch.float32) / (S - 1) / S
        self.pool = nn.AvgPool2d((S, 1))

    def forward(self, x):
        return torch.flatten(self.pool(self.row(x)), 1)


def main():
    os.makedirs(HERE, exist_ok=True)
    path = os.path.join(HERE, "tiny_rescorer.onnx")
    torch.onnx.export(MeanRed().eval(), torch.rand(2, 3, S, S), path, opset_version=11, input_names=["crops"],
                      output_names=["prob"], dynamic_axes={"crops": {0: "n"}, "prob": {0: "n"}})
    json.dump({"crop_size": S, "context": 2.0, "min_side_px": 8, "alpha": 0.5}, open(os.path.join(HERE, "tiny_rescorer.json"), "w"),
              indent=1)
    print(f"{path}: {os.path.getsize(path)} bytes")
    path = os.path.join(HERE, "tiny_rescorer_ramp.onnx")
    torch.onnx.export(RampRed().eval(), torch.rand(2, 3, S, S), path, opset_version=11, input_names=["crops"],
                      output_names=["prob"], dynamic_axes={"crops": {0: "n"}, "prob": {0: "n"}})
    json.dump({"crop_size": S, "context": 2.0, "min_side_px": 8, "alpha": 0.5, "flip_average": True},
              open(os.path.join(HERE, "tiny_rescorer_ramp.json"), "w"), indent=1)
    print(f"{path}: {os.path.getsize(path)} bytes")


if __name__ == "__main__":
    main()
