#!/usr/bin/python3
"""Second-stage handle re-scorer (issue 4): a small CNN that classifies an image crop around each
handle candidate of the detector (2x2 tiles + box fusion, as the C++ default) as a true handle
(IoU >= 0.5 with a labelled one) or not; the final handle score is
    score = det_score ** (1 - alpha) * p_classifier ** alpha
(weighted geometric mean, alpha chosen on val). Steps:

  candidates  run the committed detector on a split (tiles + fusion, score > 0.01) and cache the
              detections under --cache (outside the repository)
  train       train the classifier on DoorDetect train: the detector's own handle candidates on train
              (label = IoU >= 0.5 with a labelled handle), jittered labelled handles (positives) and
              random handle-sized crops away from handles (negatives)
  eval        handle AP on a split with and without re-scoring, for a list of alphas
  export      ONNX (opset 11) + JSON sidecar; checks OpenCV dnn against PyTorch on the same input

  OMP_WAIT_POLICY=PASSIVE /usr/bin/python3 models/tools/train_rescorer.py all [--ajar build/cli/ajar]

The committed models/handle_rescorer.onnx (since the tenth session) is the detector-feature network:
  train_rescorer.py all --arch det --size 64 --context 2 --epochs 8 --lr 2e-3 --alpha 0.1 \
      --synth $AJAR_CACHE/synth_train_7001_1200 --synth-frames 600
(`make rescorer`; the detector's backbone + PAN from its training checkpoint, --det-ckpt; the
candidates on 600 of the detector's rendered training frames join those on DoorDetect train, so
the classifier does not turn down rendered handles; ~10 min of training on 2 cores, ~25 min in all
with the candidates). The defaults without --arch det are the
previous small CNN: 48 px crops, context 3, 10 epochs, hard negatives drawn with weight
(score + 0.02)^1, alpha 0.2 and the mirrored-crop average (~10 min). All settings chosen on val.
Candidates are cached in $RESCORE_CACHE (default /work/cache/rescore).

Crop (mirrored by lib/src/detect/detector.cpp): the box clipped to the image, centre (cx, cy),
side = context * max(w, h) (at least min_side_px); cv2.warpAffine with
[[k, 0, -k (cx - side/2)], [0, k, -k (cy - side/2)]], k = S / side, to S x S, INTER_LINEAR,
border constant 114; RGB, pixel / 255, NCHW.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import eval_ap as E  # noqa: E402

HANDLE = 1
CACHE = os.environ.get("RESCORE_CACHE", "/work/cache/rescore")


# ------------------------------------------------------------------------------------------------
# crops

def crop_matrix(box, context, size, min_side):
    x1, y1, x2, y2 = box
    cx, cy = 0.5 * (x1 + x2), 0.5 * (y1 + y2)
    side = max(context * max(x2 - x1, y2 - y1), min_side)
    k = size / side
    return np.array([[k, 0, -k * (cx - 0.5 * side)], [0, k, -k * (cy - 0.5 * side)]], np.float64)


def crop(img, box, context, size, min_side):
    """8-bit BGR size x size crop around box (x1, y1, x2, y2) in image pixels, clipped to the image."""
    H, W = img.shape[:2]
    b = [min(max(box[0], 0), W), min(max(box[1], 0), H), min(max(box[2], 0), W), min(max(box[3], 0), H)]
    return cv2.warpAffine(img, crop_matrix(b, context, size, min_side), (size, size), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=(114, 114, 114))


def to_blob(crops_bgr):
    """N x S x S x 3 uint8 BGR -> N x 3 x S x S float32 RGB / 255."""
    a = np.asarray(crops_bgr)[..., ::-1].astype(np.float32) / 255.0
    return np.ascontiguousarray(a.transpose(0, 3, 1, 2))


# ------------------------------------------------------------------------------------------------
# candidates

def detect_lines(path, inputs, shown, model, threads=2, ajar=None):
    """(json line, detections [(x1,y1,x2,y2,s,c)]) of the cached `ajar detect --tiles 2 --tile-merge
    fusion --threshold 0.01` (the C++ default tiled path) output `path`, run once on `inputs` when
    absent (`shown` names them in the printed command)."""
    if not os.path.exists(path):
        ajar = ajar or os.path.join(HERE, "..", "..", "build", "cli", "ajar")
        opts = ["--model", model, "--threshold", "0.01", "--nms-iou", "0.5", "--max-detections", "100", "--tiles", "2",
                "--tile-merge", "fusion", "--threads", str(threads), "--out", path]
        print("+", ajar, "detect", shown, *opts, flush=True)
        os.makedirs(CACHE, exist_ok=True)
        subprocess.run([ajar, "detect", *inputs, *opts], check=True)
    for line in open(path):
        j = json.loads(line)
        yield j, [(d["box"][0], d["box"][1], d["box"][0] + d["box"][2], d["box"][1] + d["box"][3], d["score"],
                   E.CLASSES.index(d["class"])) for d in j.get("detections") or []]


def cache_candidates(split, model, threads=2, ajar=None):
    """[(image path, (h, w), labelled boxes (n,4) xyxy, classes (n,), detections [(x1,y1,x2,y2,s,c)])]
    of a DoorDetect split, from detect_lines, run once per split into --cache."""
    images = os.path.join(E.DATA, split, "images")
    out = []
    for j, dets in detect_lines(os.path.join(CACHE, f"{split}_tiles2_fusion.jsonl"), [images], images, model, threads,
                                ajar):
        ip = os.path.join(images, os.path.basename(j["image"]))
        h, w = j["height"], j["width"]
        stem = os.path.splitext(os.path.basename(ip))[0]
        boxes, cls = E.read_yolo_labels(os.path.join(E.DATA, split, "labels", stem + ".txt"), w, h)
        out.append((ip, (h, w), np.array(boxes, np.float32).reshape(-1, 4), np.array(cls, np.int64), dets))
    return out


def synth_candidates(folder, n, model, threads=2, ajar=None):
    """The same records as cache_candidates for the first n frames rendered by `ajar synth` in folder
    (labels: its truth.jsonl, read as train.py reads the renders for the detector), cached in --cache."""
    sys.path.insert(0, os.path.dirname(HERE))
    from train import load_synth  # the detector recipe's reader of the renders (visibility rules)
    items = load_synth(folder)[:n]
    path = os.path.join(CACHE, f"synth_{os.path.basename(os.path.normpath(folder))}_{n}_tiles2_fusion.jsonl")
    by_name = {os.path.basename(ip): (ip, b, c) for ip, b, c in items}
    out = []
    for j, dets in detect_lines(path, [ip for ip, _, _ in items], f"<{len(items)} frames of {folder}>", model, threads,
                                ajar):
        ip, boxes, cls = by_name[os.path.basename(j["image"])]
        out.append((ip, (j["height"], j["width"]), boxes, cls, dets))
    return out


def label_candidates(rec):
    """Per image: handle candidate boxes (n,4), detector scores (n,), IoU with best labelled handle."""
    res = []
    for ip, hw, gb, gc, dets in rec:
        hd = [d for d in dets if d[5] == HANDLE]
        boxes = np.array([d[:4] for d in hd], np.float64).reshape(-1, 4)
        scores = np.array([d[4] for d in hd], np.float64)
        g = gb[gc == HANDLE]
        iou = E.iou_matrix(boxes, g).max(1) if len(g) and len(boxes) else np.zeros(len(boxes))
        res.append((ip, boxes, scores, iou, g))
    return res


# ------------------------------------------------------------------------------------------------
# model

def make_model(size, width=16):
    """Small CNN, size x size RGB crop -> probability of a true handle. Blocks (3x3 conv, batch norm,
    ReLU) of width w, 2w, 2 x 4w, 8w, each followed by 2x2 max pooling, then average pooling over the
    remaining size/16 x size/16 cells, dropout and one linear unit with a sigmoid."""
    import torch.nn as nn

    def cbr(cin, cout):
        return [nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]
    w = width
    layers = (cbr(3, w) + [nn.MaxPool2d(2)] + cbr(w, 2 * w) + [nn.MaxPool2d(2)] + cbr(2 * w, 4 * w) +
              cbr(4 * w, 4 * w) + [nn.MaxPool2d(2)] + cbr(4 * w, 8 * w) + [nn.MaxPool2d(2)])
    # fixed-size pooling by a plain AvgPool2d (exports to ONNX AveragePool; OpenCV 4.6 runs it)
    layers += [nn.AvgPool2d(size // 16), nn.Flatten(), nn.Dropout(0.2), nn.Linear(8 * w, 1), nn.Sigmoid()]
    return nn.Sequential(*layers)


def make_det_model(size, det_ckpt=None, freeze_stem=5):
    """Re-scorer on the detector's own features: the fine-tuned NanoDet backbone + PAN of
    handle_detector (its training checkpoint, det_ckpt) run on the size x size crop (size a multiple
    of 32), so the candidate is seen magnified and with the detector's pretrained filters; per PAN
    level (strides 8, 16, 32) average and max pooling over the whole map, then a 2-layer MLP and a
    sigmoid. The first freeze_stem convolutions (stride 2-4) stay fixed, as in train.py."""
    import torch
    import torch.nn as nn
    from ajar_model import AjarNanoDet

    class DetFeatureClassifier(nn.Module):
        def __init__(self):
            super().__init__()
            det = AjarNanoDet()
            if det_ckpt:
                det.load_state_dict(torch.load(det_ckpt, map_location="cpu"))
            self.norm, self.base = det.norm, det.base
            for k in list(self.base.convs.keys()):  # the detector's 3x3 head convs: not used here
                if any(m is self.base.convs[k] for m in det.head3):
                    del self.base.convs[k]
            for k in [f"convolution{s}" for s in ("", "_1", "_2", "_3", "_4")][:freeze_stem]:
                for q in self.base.convs[k].parameters():
                    q.requires_grad_(False)
            ks = [size // 8, size // 16, size // 32]
            self.avg = nn.ModuleList([nn.AvgPool2d(k) for k in ks])
            self.max = nn.ModuleList([nn.MaxPool2d(k) for k in ks])
            self.fc = nn.Sequential(nn.Dropout(0.2), nn.Linear(6 * 128, 128), nn.ReLU(inplace=True),
                                    nn.Linear(128, 1), nn.Sigmoid())

        def forward(self, x):
            f = self.base.features(self.norm(x))
            v = [p(y).flatten(1) for y, p in zip(f, self.avg)] + [p(y).flatten(1) for y, p in zip(f, self.max)]
            return self.fc(torch.cat(v, 1))

        def head_parameters(self):
            return list(self.fc.parameters())

    if size % 32:
        raise SystemExit(f"--arch det needs a crop size that is a multiple of 32 (got {size})")
    return DetFeatureClassifier()


def network_factory(a):
    """(size, width) -> the re-scorer network of a.arch: 'small' (make_model) or 'det' (make_det_model)."""
    if getattr(a, "arch", "small") == "det":
        if a.step in ("train", "all") and not os.path.exists(a.det_ckpt):
            raise SystemExit(f"--arch det: detector checkpoint {a.det_ckpt} not found (models/train.sh writes it; "
                             "or give --det-ckpt)")
        return lambda size, width: make_det_model(size, a.det_ckpt if a.step in ("train", "all") else None)
    return make_model


def jitter_box(rng, box, shift, scale):
    x1, y1, x2, y2 = box
    w, h = x2 - x1, y2 - y1
    cx = 0.5 * (x1 + x2) + rng.uniform(-shift, shift) * w
    cy = 0.5 * (y1 + y2) + rng.uniform(-shift, shift) * h
    w *= np.exp(rng.uniform(-scale, scale))
    h *= np.exp(rng.uniform(-scale, scale))
    return [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]


def random_negatives(rng, g, W, H, n):
    """n draws of handle-sized boxes (sizes of the labelled handles g, or 30 x 40 px, times e^±0.7)
    in a W x H image; those overlapping a labelled handle (IoU > 0.1) are dropped."""
    sizes = (g[:, 2:] - g[:, :2]) if len(g) else np.array([[30.0, 40.0]])
    out = []
    for _ in range(n):
        wh = sizes[rng.integers(len(sizes))] * np.exp(rng.uniform(-0.7, 0.7, 2))
        wh = np.clip(wh, 6, [W / 2, H / 2])
        x = rng.uniform(0, W - wh[0]); y = rng.uniform(0, H - wh[1])
        rb = [x, y, x + wh[0], y + wh[1]]
        if len(g) and E.iou_matrix([rb], g).max() > 0.1:
            continue
        out.append(rb)
    return out


def build_train_set(a, rng):
    """Crops (N,S,S,3) uint8 and labels (N,) float32 from DoorDetect train (+ the --synth renders)."""
    rec = cache_candidates("train", a.model, a.threads, a.ajar)
    for folder in filter(None, (a.synth or "").split(",")):  # + rendered frames (their own candidates)
        rec += synth_candidates(folder, a.synth_frames, a.model, a.threads, a.ajar)
    rec = label_candidates(rec)
    X, Y, kind, score = [], [], [], []
    n_pos_cand = n_neg_cand = 0
    for ip, boxes, scores, iou, g in rec:
        img = cv2.imread(ip)
        H, W = img.shape[:2]
        for b, s, u in zip(boxes, scores, iou):
            if a.ignore_lo <= u < 0.5:
                continue  # ambiguous localisation: neither a clear hit nor a clear miss
            X.append(crop(img, b, a.context, a.size, a.min_side)); Y.append(float(u >= 0.5)); kind.append(0)
            score.append(s)
            n_pos_cand += u >= 0.5
            n_neg_cand += u < 0.5
        for gbx in g:  # jittered labelled handles
            for _ in range(a.pos_jitter):
                jb = jitter_box(rng, gbx, 0.12, 0.15)
                if E.iou_matrix([jb], [gbx])[0, 0] < 0.6:
                    continue
                X.append(crop(img, jb, a.context, a.size, a.min_side)); Y.append(1.0); kind.append(1)
                score.append(-1.0)
        for rb in random_negatives(rng, g, W, H, a.random_neg):
            X.append(crop(img, rb, a.context, a.size, a.min_side)); Y.append(0.0); kind.append(2)
            score.append(-1.0)
    print(f"train set: {len(X)} crops; detector candidates {n_pos_cand} hits / {n_neg_cand} misses; "
          f"jittered labelled {sum(k == 1 for k in kind)}; random negatives {sum(k == 2 for k in kind)}", flush=True)
    return np.stack(X), np.array(Y, np.float32), np.array(kind), np.array(score, np.float32)


def augment(rng, xb):
    """uint8 NHWC batch: horizontal flip, brightness/contrast, small colour shift."""
    xb = xb.astype(np.float32)
    flip = rng.random(len(xb)) < 0.5
    xb[flip] = xb[flip, :, ::-1]
    return photometric(rng, xb)


def photometric(rng, xb):
    """float NHWC batch: random contrast 0.7-1.3 about the mean, brightness ±30, colour shift ±10."""
    c = rng.uniform(0.7, 1.3, (len(xb), 1, 1, 1))
    b = rng.uniform(-30, 30, (len(xb), 1, 1, 1))
    col = rng.uniform(-10, 10, (len(xb), 1, 1, 3))
    m = xb.mean((1, 2, 3), keepdims=True)
    xb = np.clip((xb - m) * c + m + b + col, 0, 255)
    return xb


def train(a):
    import torch
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    syn = "".join(f"_syn{os.path.basename(os.path.normpath(d))}x{a.synth_frames}" for d in filter(None, (a.synth or "").split(",")))
    key = f"crops2_s{a.size}_c{a.context:g}_m{a.min_side:g}_j{a.pos_jitter}_r{a.random_neg}_i{a.ignore_lo:g}{syn}_seed{a.seed}.npz"
    cpath = os.path.join(CACHE, key)
    if os.path.exists(cpath):
        z = np.load(cpath)
        X, Y, kind, score = z["X"], z["Y"], z["kind"], z["score"]
        print(f"train set from {cpath}: {len(X)} crops", flush=True)
    else:
        X, Y, kind, score = build_train_set(a, rng)
        np.savez(cpath, X=X, Y=Y, kind=kind, score=score)
    model = network_factory(a)(a.size, a.width)
    if hasattr(model, "head_parameters"):  # pretrained features: a lower rate than the new head
        head = set(id(q) for q in model.head_parameters())
        body = [q for q in model.parameters() if q.requires_grad and id(q) not in head]
        opt = torch.optim.AdamW([{"params": model.head_parameters(), "lr": a.lr},
                                 {"params": body, "lr": a.lr * a.body_lr_mult}], lr=a.lr, weight_decay=1e-4)
        lrs = [a.lr, a.lr * a.body_lr_mult]
    else:
        opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=1e-4)
        lrs = a.lr
    pos, neg = np.nonzero(Y > 0.5)[0], np.nonzero(Y <= 0.5)[0]
    n_neg = min(len(neg), int(a.neg_per_pos * len(pos)))
    n = len(pos) + n_neg  # per epoch: every positive, a fresh random subset of the negatives
    # hard negatives: a detector candidate is drawn with weight (score + 0.02)^hard_power (random
    # crops with the mean weight), so the high-scoring false positives that decide AP recur
    wneg = np.where(score[neg] >= 0, np.power(np.maximum(score[neg], 0) + 0.02, a.hard_power), np.nan)
    wneg[np.isnan(wneg)] = np.nanmean(wneg)
    wneg /= wneg.sum()
    print(f"per epoch: {len(pos)} positives + {n_neg} of {len(neg)} negatives (hard power {a.hard_power:g})", flush=True)
    steps = a.epochs * (n // a.batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, lrs, total_steps=steps, pct_start=0.15)
    bce = torch.nn.BCELoss()
    t0 = time.time()
    step = 0
    for ep in range(a.epochs):
        model.train()
        perm = rng.permutation(np.concatenate([pos, rng.choice(neg, n_neg, replace=False, p=wneg)]))
        tot = 0.0
        for i in range(0, n - a.batch + 1, a.batch):
            idx = perm[i:i + a.batch]
            xb = augment(rng, X[idx])[..., ::-1] / 255.0
            xt = torch.from_numpy(np.ascontiguousarray(xb.transpose(0, 3, 1, 2))).float()
            yt = torch.from_numpy(Y[idx])
            p = model(xt).squeeze(1)
            loss = bce(p, yt)
            opt.zero_grad(); loss.backward(); opt.step(); sched.step(); step += 1
            tot += float(loss) * len(idx)
        print(f"epoch {ep + 1}/{a.epochs} loss {tot / n:.4f} {time.time() - t0:.0f} s", flush=True)
        if time.time() - t0 > a.budget_min * 60:
            print("time budget reached", flush=True)
            break
    model.eval()
    torch.save({"state": model.state_dict(), "args": vars(a)}, a.ckpt)
    print(f"saved {a.ckpt}; training {time.time() - t0:.0f} s", flush=True)
    return model


def load_model(a, factory=None):
    """The checkpoint a.ckpt; its crop geometry overrides a's. factory(size, width) builds the network
    (default: make_model)."""
    import torch
    ck = torch.load(a.ckpt)
    for k in ("size", "context", "min_side", "width"):  # the crop geometry the classifier was trained on
        setattr(a, k, ck["args"][k])
    a.arch = ck["args"].get("arch", "small")
    model = (factory or network_factory(a))(a.size, a.width)
    model.load_state_dict(ck["state"])
    model.eval()
    return model


def crop_outputs(model, img, boxes, a):
    """The network's outputs (n, k) on the crops around boxes, and (with a.flip_average) on their
    left-right mirrors (else None). The caller holds torch.no_grad()."""
    import torch
    crops = [crop(img, b, a.context, a.size, a.min_side) for b in boxes]
    y = model(torch.from_numpy(to_blob(crops))).numpy().astype(np.float64)
    ym = model(torch.from_numpy(to_blob([c[:, ::-1] for c in crops]))).numpy() if a.flip_average else None
    return y, ym


def classify(model, rec_labelled, a):
    """Classifier probability for every handle candidate, per image."""
    import torch
    torch.set_num_threads(a.threads)
    out = []
    with torch.no_grad():
        for ip, boxes, scores, iou, g in rec_labelled:
            if not len(boxes):
                out.append(np.zeros(0)); continue
            y, ym = crop_outputs(model, cv2.imread(ip), boxes, a)
            p = y[:, 0]
            if ym is not None:  # mean with the classifier's output on the mirrored crops
                p = 0.5 * (p + ym[:, 0])
            out.append(p)
    return out


def combined(s, p, alpha):
    return np.power(np.maximum(s, 1e-12), 1 - alpha) * np.power(np.maximum(p, 1e-12), alpha)


def handle_ap(rec, probs, alpha, score_thr=0.01):
    dets, gts = [], []
    for (ip, hw, gb, gc, d), p in zip(rec, probs):
        hd = [x for x in d if x[5] == HANDLE]
        if alpha is not None and len(hd):
            sc = combined(np.array([x[4] for x in hd]), p, alpha)
            # as the C++ Detector: a re-scored box must still clear the score threshold (0.01)
            hd = [(*x[:4], float(s), HANDLE) for x, s in zip(hd, sc) if s > score_thr]
        dets.append(hd); gts.append((gb, gc))
    return E.evaluate(dets, gts)["ap50"]["handle"]


def evaluate(a, split):
    model = load_model(a)
    rec = cache_candidates(split, a.model, a.threads, a.ajar)
    probs = classify(model, label_candidates(rec), a)
    # classifier alone as a ranking of hits vs misses
    lab = label_candidates(rec)
    y = np.concatenate([l[3] >= 0.5 for l in lab]); p = np.concatenate(probs); s = np.concatenate([l[2] for l in lab])
    res = {"split": split, "candidates": int(len(y)), "hits": int(y.sum()),
           "auc_detector": auc(y, s), "auc_classifier": auc(y, p), "handle_ap": {}}
    res["handle_ap"]["none"] = handle_ap(rec, probs, None)
    for al in a.alphas:
        res["handle_ap"][f"{al:g}"] = handle_ap(rec, probs, al)
    print(json.dumps(res), flush=True)
    return res


def auc(y, s):
    o = np.argsort(s, kind="stable")
    r = np.empty(len(s)); r[o] = np.arange(1, len(s) + 1)
    npos = y.sum(); nneg = len(y) - npos
    return float((r[y].sum() - npos * (npos + 1) / 2) / max(npos * nneg, 1))


def export(a):
    import torch
    model = load_model(a)
    x = torch.rand(4, 3, a.size, a.size)
    torch.onnx.export(model, x, a.onnx, opset_version=11, input_names=["crops"], output_names=["prob"],
                      dynamic_axes={"crops": {0: "n"}, "prob": {0: "n"}})
    side = {"what": "second-stage handle re-scorer (models/tools/train_rescorer.py)",
            "arch": {"small": "small CNN (make_model)", "det": "the detector's backbone + PAN on the crop, pooled, "
                     "MLP (make_det_model)"}[a.arch], "crop_size": a.size,
            "context": a.context, "min_side_px": a.min_side, "alpha": a.alpha, "flip_average": bool(a.flip_average),
            "pad": 114, "rgb": True,
            "scale": 1 / 255, "input": "crops N x 3 x S x S", "output": "prob N x 1 (sigmoid)",
            "score": "det_score^(1-alpha) * p^alpha, p = prob (flip_average: mean of prob on the crop and on "
                     "its left-right mirror)", "opset": 11}
    json.dump(side, open(os.path.splitext(a.onnx)[0] + ".json", "w"), indent=1)
    worst, real, ref = check_opencv(model, a)
    print(f"exported {a.onnx} ({os.path.getsize(a.onnx)} bytes); OpenCV {cv2.__version__} dnn vs PyTorch "
          f"max abs diff {worst:.2e} (random input, batches 1, 7, 64), {real:.2e} on {len(ref)} val crops "
          f"(p from {ref[..., 0].min():.3f} to {ref[..., 0].max():.3f})", flush=True)


def check_opencv(model, a):
    """OpenCV dnn (a.onnx) against PyTorch: max abs difference on random batches of 1, 7, 64 crops and
    on the handle candidates of the first 4 val images; returns (random, real, PyTorch output)."""
    import torch
    net = cv2.dnn.readNetFromONNX(a.onnx)
    worst = 0.0
    for n in (1, 7, 64):
        xb = torch.rand(n, 3, a.size, a.size)
        with torch.no_grad():
            ref = model(xb).numpy()
        net.setInput(xb.numpy())
        got = net.forward()
        worst = max(worst, float(np.abs(got.reshape(ref.shape) - ref).max()))
    crops = []
    for ip, boxes, *_ in label_candidates(cache_candidates("val", a.model, a.threads, a.ajar))[:4]:
        img = cv2.imread(ip)
        crops += [crop(img, b, a.context, a.size, a.min_side) for b in boxes]
    xb = to_blob(crops)
    with torch.no_grad():
        ref = model(torch.from_numpy(xb)).numpy()
    net.setInput(xb)
    got = net.forward().reshape(ref.shape)
    return worst, float(np.abs(got - ref).max()), ref


def add_common_args(ap):
    """The options the re-scorer and the refiner (train_refiner.py) share: candidates, crop geometry,
    network width and the training loop."""
    ap.add_argument("--model", default=os.path.join(HERE, "..", "handle_detector.onnx"))
    ap.add_argument("--split", default="val")
    ap.add_argument("--ajar", default=None, help="the ajar CLI that makes the candidates (default build/cli/ajar)")
    ap.add_argument("--size", type=int, default=48, help="crop side S, px (multiple of 16)")
    ap.add_argument("--context", type=float, default=3.0, help="crop side / longer box side")
    ap.add_argument("--min-side", type=float, default=16.0, help="smallest crop side in image px")
    ap.add_argument("--width", type=int, default=16, help="channels of the first conv block")
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--pos-jitter", type=int, default=4, help="jittered copies per labelled handle")
    ap.add_argument("--random-neg", type=int, default=8, help="random negative crops per image")
    ap.add_argument("--neg-per-pos", type=float, default=2.0, help="negatives drawn per positive each epoch")
    ap.add_argument("--hard-power", type=float, default=1.0, help="negative sampling weight (det score + 0.02)^this")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--budget-min", type=float, default=25)
    ap.add_argument("--alpha", type=float, default=0.2, help="exponent written to the sidecar")
    ap.add_argument("--flip-average", type=int, default=1, help="1: p = mean over the crop and its mirror")
    ap.add_argument("--json", default=None)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("step", choices=["candidates", "train", "eval", "export", "all"])
    add_common_args(ap)
    ap.add_argument("--ignore-lo", type=float, default=0.5, help="candidates with IoU in [this, 0.5) are left out")
    ap.add_argument("--alphas", default="0.1,0.15,0.2,0.25,0.3,0.4,0.5,1")
    ap.add_argument("--ckpt", default=os.path.join(CACHE, "rescorer.pt"))
    ap.add_argument("--arch", choices=["small", "det"], default="small",
                    help="small: the 135k-parameter CNN; det: the detector's own backbone + PAN on the crop")
    ap.add_argument("--det-ckpt", default=os.path.join(os.environ.get("AJAR_CACHE", os.path.expanduser("~/.cache/ajar")),
                                                    "train", "handle_detector_state.pt"),
                    help="--arch det: the detector's training checkpoint (state dict; models/train.sh leaves it in "
                         "$AJAR_CACHE/train/handle_detector_state.pt)")
    ap.add_argument("--synth", default=None, help="train: also the candidates on frames rendered by ajar synth (DIR[,DIR])")
    ap.add_argument("--synth-frames", type=int, default=600, help="--synth: the first N frames of each folder")
    ap.add_argument("--body-lr-mult", type=float, default=0.1, help="--arch det: learning rate of the features / --lr")
    ap.add_argument("--onnx", default=os.path.join(HERE, "..", "handle_rescorer.onnx"))
    a = ap.parse_args()
    a.alphas = [float(x) for x in a.alphas.split(",")]
    if a.step == "candidates":
        cache_candidates(a.split, a.model, a.threads, a.ajar)
    run_steps(a, train, evaluate, export)


def run_steps(a, train_fn, evaluate_fn, export_fn):
    """The train / eval (JSON to a.json) / export steps of a.step ("all" = the three in order)."""
    if a.step in ("train", "all"):
        train_fn(a)
    if a.step in ("eval", "all"):
        res = evaluate_fn(a, a.split)
        if a.json:
            json.dump(res, open(a.json, "w"), indent=1)
    if a.step in ("export", "all"):
        export_fn(a)


if __name__ == "__main__":
    sys.exit(main())
