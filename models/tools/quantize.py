#!/usr/bin/python3
"""Static int8 quantisation of the ajar detector into a QDQ ONNX model for ONNX Runtime (issue 31).

ONNX Runtime's own Python tools (onnxruntime.quantization) are not available on this machine, so
this is the project's own quantiser. It writes the standard QDQ form (QuantizeLinear /
DequantizeLinear pairs around float operators) that ONNX Runtime's graph optimiser fuses into
integer kernels (QLinearConv, ...); the scheme is the usual post-training static one (Jacob et al.,
"Quantization and Training of Neural Networks for Efficient Integer-Arithmetic-Only Inference",
CVPR 2018; Krishnamoorthi, "Quantizing deep convolutional networks for efficient inference",
arXiv 1806.08342):

* weights: int8, symmetric, per output channel (scale_c = max|w_c| / 127, zero point 0);
* biases: int32 with scale = input scale x weight scale_c (what QLinearConv needs);
* activations: uint8, asymmetric, per tensor, on every Conv input and output; the range comes from
  calibration images run through the same network in PyTorch (forward hooks on each Conv; the
  ONNX Conv is matched to its PyTorch module by the weight initialiser's name). `--calib minmax`
  takes the observed min / max, `--calib percentile` the 0.01 / 99.99 % points (outliers clipped);
* the network's last 1x1 head convolutions (class logits, box distributions) stay float: they are
  cheap, and their outputs feed sigmoid / softmax directly.

The result has opset 13 (per-channel DequantizeLinear needs it; the fp32 graph's Softmax is over its
last axis, where opsets 11 and 13 agree). OpenCV 4.6 dnn cannot run it: `ajar detect --engine ort`.

  /usr/bin/python3 models/tools/quantize.py --model models/handle_detector.onnx \
      --out models/handle_detector_int8.onnx [--calib-split val --calib-images 64 --calib minmax]

The sidecar (.json) and names (.names) are copied next to the output, with "quantized" recorded.
"""
import argparse
import glob
import json
import os
import shutil
import sys

import numpy as np
import onnx
import torch
from onnx import TensorProto, helper, numpy_helper

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def calibrate(model, size, images, method):
    """Runs `images` (BGR uint8) through `model` (AjarNanoDet) at `size`; returns
    {conv weight parameter name: ((in_lo, in_hi), (out_lo, out_hi))}."""
    import eval_ap
    pname = {id(p): n for n, p in model.named_parameters()}
    stats = {}
    hooks = []

    def hook(name):
        def f(mod, inp, out):
            for k, t in (("in", inp[0]), ("out", out)):
                v = t.detach().flatten()
                if method == "percentile":
                    # 0.01 / 99.99 % points over a random subsample (torch.quantile has a size cap)
                    if v.numel() > 4_000_000:
                        v = v[torch.randint(v.numel(), (4_000_000,))]
                    lo, hi = torch.quantile(v, 1e-4).item(), torch.quantile(v, 1 - 1e-4).item()
                else:
                    lo, hi = v.min().item(), v.max().item()
                s = stats.setdefault(name, {}).setdefault(k, [[], []])
                s[0].append(lo)
                s[1].append(hi)
        return f

    for m in model.modules():
        if isinstance(m, torch.nn.Conv2d):
            hooks.append(m.register_forward_hook(hook(pname[id(m.weight)])))
    with torch.no_grad():
        for img in images:
            blob, _ = eval_ap.letterbox(img, size)
            model(torch.from_numpy(blob))
    for h in hooks:
        h.remove()
    out = {}
    for name, s in stats.items():
        agg = lambda lohi: (float(np.min(lohi[0])), float(np.max(lohi[1]))) if method == "minmax" else \
            (float(np.mean(lohi[0])), float(np.mean(lohi[1])))
        out[name] = (agg(s["in"]), agg(s["out"]))
    return out


def uint8_qparams(lo, hi):
    """Asymmetric uint8: the range is widened to hold 0 (exact zero padding)."""
    lo, hi = min(lo, 0.0), max(hi, 0.0)
    scale = (hi - lo) / 255.0 if hi > lo else 1.0
    zp = int(np.clip(round(-lo / scale), 0, 255))
    return np.float32(scale), np.uint8(zp)


def quantize(fp32_path, out_path, ranges, skip_prefixes=("m.cls.", "m.reg."), propagate=True):
    m = onnx.load(fp32_path)
    g = m.graph
    for o in m.opset_import:
        if o.domain in ("", "ai.onnx"):
            o.version = max(o.version, 13)
    inits = {i.name: i for i in g.initializer}
    consumers = {}
    for n in g.node:
        for i in n.input:
            consumers.setdefault(i, []).append(n)
    act = {}  # tensor name -> [lo, hi]
    convs = []
    for n in g.node:
        if n.op_type != "Conv" or len(n.input) < 2 or n.input[1] not in inits:
            continue
        wname = n.input[1]
        key = wname[2:] if wname.startswith("m.") else wname
        if wname.startswith(skip_prefixes) or key not in ranges:
            continue
        (ilo, ihi), (olo, ohi) = ranges[key]
        for t, lo, hi in ((n.input[0], ilo, ihi), (n.output[0], olo, ohi)):
            r = act.setdefault(t, [lo, hi])
            r[0], r[1] = min(r[0], lo), max(r[1], hi)
        convs.append(n)
    if not convs:
        sys.exit(f"quantize: no Conv of {fp32_path} matched the calibration (not an ajar detector?)")
    if propagate:
        # Ranges that follow exactly from calibrated ones, so that ONNX Runtime also runs these
        # operators on uint8 (QLinearLeakyRelu, QLinearConcat, uint8 MaxPool) instead of
        # dequantising around them: LeakyRelu maps the range through itself, MaxPool keeps it,
        # Concat takes the union of its inputs'.
        for n in g.node:
            if n.op_type == "LeakyRelu" and n.input[0] in act:
                alpha = next((helper.get_attribute_value(x) for x in n.attribute if x.name == "alpha"), 0.01)
                lo, hi = act[n.input[0]]
                f = lambda v: v if v >= 0 else alpha * v
                r = [f(lo), f(hi)]
            elif n.op_type == "MaxPool" and n.input[0] in act:
                r = list(act[n.input[0]])
            elif n.op_type == "Concat" and all(i in act for i in n.input):
                r = [min(act[i][0] for i in n.input), max(act[i][1] for i in n.input)]
            else:
                continue
            o = act.setdefault(n.output[0], r)
            o[0], o[1] = min(o[0], r[0]), max(o[1], r[1])

    new_nodes, new_inits = [], []
    qp = {t: uint8_qparams(*r) for t, r in act.items()}
    # activations: T -> Q -> DQ -> every former consumer of T
    graph_outputs = {o.name for o in g.output}
    for t, (scale, zp) in qp.items():
        sn, zn = t + "_qscale", t + "_qzp"
        new_inits += [numpy_helper.from_array(np.array(scale, np.float32), sn),
                      numpy_helper.from_array(np.array(zp, np.uint8), zn)]
        q = helper.make_node("QuantizeLinear", [t, sn, zn], [t + "_q"], name=t + "_Q")
        dq = helper.make_node("DequantizeLinear", [t + "_q", sn, zn], [t + "_dq"], name=t + "_DQ")
        new_nodes.append((t, q, dq))
        for c in consumers.get(t, []):
            for k, i in enumerate(c.input):
                if i == t:
                    c.input[k] = t + "_dq"
        if t in graph_outputs:
            sys.exit(f"quantize: tensor {t} is a graph output; not supported")
    # weights and biases
    drop = set()
    wq_nodes = []

    def dequantized(n, k, q, scale, tag):
        """Replace input k of node n (an initialiser) by DequantizeLinear(q, scale, 0) per channel."""
        name = n.input[k]
        new_inits.extend([numpy_helper.from_array(q, f"{name}_{tag}"),
                          numpy_helper.from_array(scale, f"{name}_{tag}_scale"),
                          numpy_helper.from_array(np.zeros(q.shape[0], q.dtype), f"{name}_{tag}_zp")])
        wq_nodes.append(helper.make_node("DequantizeLinear", [f"{name}_{tag}", f"{name}_{tag}_scale", f"{name}_{tag}_zp"],
                                         [name + "_dq"], name=name + "_DQ", axis=0))
        drop.add(name)
        n.input[k] = name + "_dq"

    for n in convs:
        w = numpy_helper.to_array(inits[n.input[1]]).astype(np.float32)
        cmax = np.abs(w.reshape(w.shape[0], -1)).max(1)
        ws = np.where(cmax > 0, cmax / 127.0, 1.0).astype(np.float32)
        dequantized(n, 1, np.clip(np.round(w / ws.reshape(-1, 1, 1, 1)), -127, 127).astype(np.int8), ws, "int8")
        if len(n.input) > 2 and n.input[2] in inits:
            b = numpy_helper.to_array(inits[n.input[2]]).astype(np.float64)
            s_in = float(qp[n.input[0].removesuffix("_dq")][0])
            bs = (s_in * ws.astype(np.float64)).astype(np.float32)
            dequantized(n, 2, np.clip(np.round(b / bs), -2**31, 2**31 - 1).astype(np.int32), bs, "int32")
    # rebuild the node list in topological order: each activation's Q/DQ right after its producer
    # (or first, for the graph input)
    after = {}
    first = []
    producers = {o: n.name or id(n) for n in g.node for o in n.output}
    for t, q, dq in new_nodes:
        if t in producers:
            after.setdefault(t, []).extend([q, dq])
        else:
            first.extend([q, dq])
    nodes = list(wq_nodes) + first
    for n in g.node:
        nodes.append(n)
        for o in n.output:
            nodes.extend(after.get(o, []))
    still_used = {i for n in nodes for i in n.input}
    keep_inits = [i for i in g.initializer if i.name not in drop or i.name in still_used]
    del g.node[:]
    g.node.extend(nodes)
    del g.initializer[:]
    g.initializer.extend(keep_inits + new_inits)
    onnx.checker.check_model(m)
    onnx.save(m, out_path)
    return len(convs), len(qp)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=os.path.join(HERE, "..", "handle_detector.onnx"), help="fp32 ajar detector ONNX")
    ap.add_argument("--out", required=True)
    ap.add_argument("--calib-split", default="val", help="DoorDetect split of the calibration images (never test)")
    ap.add_argument("--calib-images", type=int, default=64)
    ap.add_argument("--calib", choices=("minmax", "percentile"), default="minmax")
    ap.add_argument("--convs-only", action="store_true",
                    help="quantise only the Conv inputs / outputs (not the LeakyRelu, Concat, MaxPool between)")
    a = ap.parse_args()
    if a.calib_split == "test":
        sys.exit("quantize: calibrating on test would tune the reported figures to it; use val or train")
    import cv2
    import eval_ap
    from onnx_state import input_size, load_model_from_onnx
    model = load_model_from_onnx(a.model)
    size = input_size(a.model)
    paths = sorted(glob.glob(os.path.join(eval_ap.DATA, a.calib_split, "images", "*.jpg")))
    if not paths:
        sys.exit(f"quantize: no images in {eval_ap.DATA}/{a.calib_split}/images")
    step = max(1, len(paths) // a.calib_images)
    imgs = [cv2.imread(p) for p in paths[::step][:a.calib_images]]
    ranges = calibrate(model, size, imgs, a.calib)
    nconv, nact = quantize(a.model, a.out, ranges, propagate=not a.convs_only)
    stem_in, stem_out = os.path.splitext(a.model)[0], os.path.splitext(a.out)[0]
    if os.path.exists(stem_in + ".names"):
        shutil.copy(stem_in + ".names", stem_out + ".names")
    side = json.load(open(stem_in + ".json")) if os.path.exists(stem_in + ".json") else {}
    side.update({"quantized": {"weights": "int8 symmetric per channel", "activations": "uint8 per tensor",
                               "calibration": f"{a.calib}, {len(imgs)} DoorDetect {a.calib_split} images",
                               "from": os.path.basename(a.model), "engine": "ort"},
                 "opset": 13})
    json.dump(side, open(stem_out + ".json", "w"), indent=1)
    print(f"quantize: {a.out}: {nconv} Conv int8 ({nact} activation tensors uint8), "
          f"{os.path.getsize(a.out) / 2**20:.1f} MB (fp32 {os.path.getsize(a.model) / 2**20:.1f} MB); "
          f"calibration {a.calib} on {len(imgs)} {a.calib_split} images at {size} px")


if __name__ == "__main__":
    main()
