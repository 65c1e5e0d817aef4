#!/usr/bin/python3
"""Second-stage handle refiner (issue 4): the re-scorer's crop classifier (train_rescorer.py) with a
second head that regresses the labelled handle's box from the crop around a detector candidate, as the
box head of a two-stage detector (Faster R-CNN's per-RoI regression, here on image crops).

Why: on DoorDetect val the detector's handle candidates (2x2 tiles + box fusion) reach a labelled
handle at IoU >= 0.3 for 85 % of the handles but at IoU >= 0.5 for only 70 %; moving every candidate
with IoU in [0.3, 0.5) onto its handle would lift val handle AP from 0.427 to 0.558 (an oracle, measured
with this script's `oracle` step). Handles are 10-30 px, so IoU 0.5 needs 2-3 px accuracy.

Output per crop: [p, d_x1, d_y1, d_x2, d_y2]: p = probability that the candidate lies on a handle
(label: IoU >= --cls-iou with a labelled one), d = (labelled box - candidate box) / side, where side
is the crop side in image pixels (context * longer side of the clipped box, at least min_side); the
refined box is candidate + d * side. The final score is det_score^(1-alpha) * p^alpha as for the
re-scorer; with flip_average the crop's left-right mirror is classified too and its deltas mirrored
back ((d_x1, d_y1, d_x2, d_y2) -> (-d_x2, d_y1, -d_x1, d_y2)) and averaged.

  OMP_WAIT_POLICY=PASSIVE /usr/bin/python3 models/tools/train_refiner.py all [--ajar build/cli/ajar]

Steps: oracle (the AP bound above), figure (a contact sheet of such candidates), train, eval (handle
AP on --split with the re-combined score and 0 / 0.25 / 0.5 / 1 of the predicted box deltas applied,
with and without a re-run of NMS over the moved boxes), export (ONNX opset 11 + JSON sidecar, OpenCV
dnn checked against PyTorch). Candidates are those of train_rescorer.py, cached in $RESCORE_CACHE.

Result (eval step on val, models/README.md "Box refinement"): not adopted. The box head moves only
14-17 % of the [0.3, 0.5) candidates above IoU 0.5; most of those disagreements are the labels' box
conventions (knob with or without its rosette, lever with or without the backplate), which no crop
regressor can learn.
"""
import argparse
import json
import os
import sys
import time

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import eval_ap as E  # noqa: E402
import train_rescorer as RS  # noqa: E402

HANDLE = RS.HANDLE


def crop_side(box, context, min_side, hw):
    """Crop side in image pixels for box (x1, y1, x2, y2), clipped to the image as RS.crop does."""
    H, W = hw
    b = [min(max(box[0], 0), W), min(max(box[1], 0), H), min(max(box[2], 0), W), min(max(box[3], 0), H)]
    return max(context * max(b[2] - b[0], b[3] - b[1]), min_side), np.array(b, np.float64)


def deltas(cand, gt, context, min_side, hw):
    side, b = crop_side(cand, context, min_side, hw)
    return (np.asarray(gt, np.float64) - b) / side


def apply_deltas(cand, d, context, min_side, hw):
    side, b = crop_side(cand, context, min_side, hw)
    return b + np.asarray(d, np.float64) * side


def mirror_deltas(d):
    """Deltas of the left-right mirrored crop (mirror about the crop centre = the box centre)."""
    d = np.asarray(d)
    return np.stack([-d[..., 2], d[..., 1], -d[..., 0], d[..., 3]], -1)


# ------------------------------------------------------------------------------------------------
# model

def make_model(size, width=16):
    """The re-scorer's trunk (3x3 conv + BN + ReLU blocks of w, 2w, 2 x 4w, 8w channels with 2x2 max
    pooling), then two heads on the final 8w x size/16 x size/16 map: average pooling -> dropout ->
    linear -> sigmoid (p), and flatten (the spatial layout matters for a box) -> linear 64 -> ReLU ->
    linear 4 (deltas). Output N x 5 = [p, d_x1, d_y1, d_x2, d_y2]."""
    import torch
    import torch.nn as nn

    def cbr(cin, cout):
        return [nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]
    w = width
    cells = size // 16

    class Refiner(nn.Module):
        def __init__(self):
            super().__init__()
            self.trunk = nn.Sequential(*(cbr(3, w) + [nn.MaxPool2d(2)] + cbr(w, 2 * w) + [nn.MaxPool2d(2)] +
                                         cbr(2 * w, 4 * w) + cbr(4 * w, 4 * w) + [nn.MaxPool2d(2)] +
                                         cbr(4 * w, 8 * w) + [nn.MaxPool2d(2)]))
            self.cls = nn.Sequential(nn.AvgPool2d(cells), nn.Flatten(), nn.Dropout(0.2), nn.Linear(8 * w, 1), nn.Sigmoid())
            self.box = nn.Sequential(nn.Flatten(), nn.Linear(8 * w * cells * cells, 64), nn.ReLU(inplace=True),
                                     nn.Linear(64, 4))

        def forward(self, x):
            f = self.trunk(x)
            return torch.cat([self.cls(f), self.box(f)], 1)
    return Refiner()


# ------------------------------------------------------------------------------------------------
# data

def build_train_set(a, rng):
    """Crops (N,S,S,3) uint8, class labels (N,), box targets (N,4), target mask (N,), kind, det score."""
    rec = RS.label_candidates(RS.cache_candidates("train", a.model, a.threads, a.ajar))
    X, Y, T, M, kind, score = [], [], [], [], [], []
    hw_of = {}
    for ip, boxes, scores, iou, g in rec:
        img = cv2.imread(ip)
        H, W = img.shape[:2]
        hw_of[ip] = (H, W)
        ious = E.iou_matrix(boxes, g) if len(g) and len(boxes) else np.zeros((len(boxes), 0))

        def add(b, k, s):
            u = E.iou_matrix([b], g)[0] if len(g) else np.zeros(0)
            j = int(np.argmax(u)) if len(u) else -1
            best = float(u[j]) if j >= 0 else 0.0
            if a.cls_ignore_lo <= best < a.cls_iou:
                cls = -1.0  # ambiguous for the classifier; the box head still learns from it
            else:
                cls = float(best >= a.cls_iou)
            has_t = best >= a.reg_iou
            if cls < 0 and not has_t:
                return
            X.append(RS.crop(img, b, a.context, a.size, a.min_side)); Y.append(cls); kind.append(k); score.append(s)
            T.append(deltas(b, g[j], a.context, a.min_side, (H, W)) if has_t else np.zeros(4)); M.append(float(has_t))
        for b, s in zip(boxes, scores):
            add(b, 0, s)
        for gbx in g:  # jittered labelled handles: positives, and box targets from the range of candidate errors
            for _ in range(a.pos_jitter):
                jb = RS.jitter_box(rng, gbx, a.jitter_shift, a.jitter_scale)
                if E.iou_matrix([jb], [gbx])[0, 0] < a.reg_iou:
                    continue
                add(jb, 1, -1.0)
        for rb in RS.random_negatives(rng, g, W, H, a.random_neg):  # handle-sized crops away from handles
            add(rb, 2, -1.0)
    Y = np.array(Y, np.float32); M = np.array(M, np.float32); kind = np.array(kind)
    print(f"train set: {len(X)} crops; class positives {int((Y == 1).sum())}, negatives {int((Y == 0).sum())}, "
          f"ignored {int((Y < 0).sum())}; box targets {int(M.sum())} (detector candidates "
          f"{int(M[kind == 0].sum())}, jittered labelled {int(M[kind == 1].sum())})", flush=True)
    return np.stack(X), Y, np.array(T, np.float32), M, kind, np.array(score, np.float32)


def augment(rng, xb, tb):
    """RS.augment's photometric jitter; a horizontal flip mirrors the box targets too."""
    xb = xb.astype(np.float32)
    tb = tb.copy()
    flip = rng.random(len(xb)) < 0.5
    xb[flip] = xb[flip, :, ::-1]
    tb[flip] = mirror_deltas(tb[flip])
    return RS.photometric(rng, xb), tb


def train(a):
    import torch
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    key = (f"refine1_s{a.size}_c{a.context:g}_m{a.min_side:g}_j{a.pos_jitter}x{a.jitter_shift:g}x{a.jitter_scale:g}"
           f"_r{a.random_neg}_ci{a.cls_iou:g}_{a.cls_ignore_lo:g}_ri{a.reg_iou:g}_seed{a.seed}.npz")
    cpath = os.path.join(RS.CACHE, key)
    if os.path.exists(cpath):
        z = np.load(cpath)
        X, Y, T, M, kind, score = z["X"], z["Y"], z["T"], z["M"], z["kind"], z["score"]
        print(f"train set from {cpath}: {len(X)} crops", flush=True)
    else:
        X, Y, T, M, kind, score = build_train_set(a, rng)
        np.savez(cpath, X=X, Y=Y, T=T, M=M, kind=kind, score=score)
    model = make_model(a.size, a.width)
    opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=1e-4)
    pos = np.nonzero((Y == 1) | ((Y < 0) & (M > 0)))[0]  # every box target and every positive
    neg = np.nonzero(Y == 0)[0]
    n_neg = min(len(neg), int(a.neg_per_pos * len(pos)))
    n = len(pos) + n_neg
    wneg = np.where(score[neg] >= 0, np.power(np.maximum(score[neg], 0) + 0.02, a.hard_power), np.nan)
    wneg[np.isnan(wneg)] = np.nanmean(wneg)
    wneg /= wneg.sum()
    print(f"per epoch: {len(pos)} positives / box targets + {n_neg} of {len(neg)} negatives", flush=True)
    steps = a.epochs * (n // a.batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, a.lr, total_steps=steps, pct_start=0.15)
    t0 = time.time()
    for ep in range(a.epochs):
        model.train()
        perm = rng.permutation(np.concatenate([pos, rng.choice(neg, n_neg, replace=False, p=wneg)]))
        tot_c = tot_b = 0.0
        for i in range(0, n - a.batch + 1, a.batch):
            idx = perm[i:i + a.batch]
            xb, tb = augment(rng, X[idx], T[idx])
            xt = torch.from_numpy(np.ascontiguousarray((xb[..., ::-1] / 255.0).transpose(0, 3, 1, 2))).float()
            out = model(xt)
            y = torch.from_numpy(Y[idx]); mk = torch.from_numpy(M[idx])
            valid = y >= 0
            lc = torch.nn.functional.binary_cross_entropy(out[valid, 0], y[valid]) if valid.any() else out.sum() * 0
            l1 = torch.nn.functional.smooth_l1_loss(out[:, 1:], torch.from_numpy(tb).float(), reduction="none",
                                                    beta=a.l1_beta).sum(1)
            lb = (l1 * mk).sum() / mk.sum().clamp(min=1)
            loss = lc + a.box_weight * lb
            opt.zero_grad(); loss.backward(); opt.step(); sched.step()
            tot_c += float(lc) * len(idx); tot_b += float(lb) * len(idx)
        print(f"epoch {ep + 1}/{a.epochs} cls {tot_c / n:.4f} box {tot_b / n:.5f} {time.time() - t0:.0f} s", flush=True)
        if time.time() - t0 > a.budget_min * 60:
            print("time budget reached", flush=True)
            break
    model.eval()
    torch.save({"state": model.state_dict(), "args": vars(a)}, a.ckpt)
    print(f"saved {a.ckpt}; training {time.time() - t0:.0f} s", flush=True)
    return model


def run(model, rec, a):
    """Per image: (p (n,), refined boxes (n,4)) for the handle candidates of rec (RS.cache_candidates)."""
    import torch
    torch.set_num_threads(a.threads)
    out = []
    with torch.no_grad():
        for ip, hw, gb, gc, dets in rec:
            hd = [d for d in dets if d[5] == HANDLE]
            if not hd:
                out.append((np.zeros(0), np.zeros((0, 4))))
                continue
            y, ym = RS.crop_outputs(model, cv2.imread(ip), [d[:4] for d in hd], a)
            if ym is not None:
                y[:, 0] = 0.5 * (y[:, 0] + ym[:, 0])
                y[:, 1:] = 0.5 * (y[:, 1:] + mirror_deltas(ym[:, 1:]))
            boxes = np.array([apply_deltas(d[:4], t, a.context, a.min_side, hw) for d, t in zip(hd, y[:, 1:])])
            out.append((y[:, 0], boxes))
    return out


def nms(boxes, scores, thr):
    keep = []
    o = np.argsort(-scores)
    while len(o):
        i = o[0]
        keep.append(i)
        if len(o) == 1:
            break
        u = E.iou_matrix(boxes[[i]], boxes[o[1:]])[0]
        o = o[1:][u <= thr]
    return keep


def handle_ap(rec, res, alpha, refine, nms_iou, score_thr=0.01):
    """Handle AP@0.5 with the scores re-combined (alpha; None = detector score) and the boxes moved by
    the fraction `refine` of the predicted deltas (0 = as detected, 1 = fully refined), then NMS
    over the handle boxes at nms_iou (None = none)."""
    dets, gts = [], []
    for (ip, hw, gb, gc, d), (p, rb) in zip(rec, res):
        hd = [x for x in d if x[5] == HANDLE]
        if hd:
            s = np.array([x[4] for x in hd])
            if alpha is not None:
                s = RS.combined(s, p, alpha)
            b0 = np.array([x[:4] for x in hd], np.float64)
            b = b0 + refine * (rb - b0)
            k = np.nonzero(s > score_thr)[0]
            if nms_iou is not None and len(k):
                k = k[nms(b[k], s[k], nms_iou)]
            hd = [(*b[i], float(s[i]), HANDLE) for i in k]
        dets.append(hd); gts.append((gb, gc))
    return E.evaluate(dets, gts)["ap50"]["handle"]


def evaluate(a, split):
    model = RS.load_model(a, make_model)
    rec = RS.cache_candidates(split, a.model, a.threads, a.ajar)
    res = run(model, rec, a)
    lab = RS.label_candidates(rec)
    y = np.concatenate([l[3] >= 0.5 for l in lab]) if lab else np.zeros(0, bool)
    s = np.concatenate([l[2] for l in lab]); p = np.concatenate([r[0] for r in res])
    # IoU of each candidate with its labelled handle before and after refinement
    before, after = [], []
    for (ip, boxes, scores, iou, g), (pp, rb) in zip(lab, res):
        if len(g) and len(boxes):
            before += list(E.iou_matrix(boxes, g).max(1)); after += list(E.iou_matrix(rb, g).max(1))
    before, after = np.array(before), np.array(after)
    out = {"split": split, "candidates": int(len(y)), "hits_before": int((before >= 0.5).sum()),
           "hits_after": int((after >= 0.5).sum()), "auc_detector": RS.auc(y, s), "auc_classifier": RS.auc(y, p),
           "iou_after_by_iou_before": {}, "handle_ap": {}}
    for lo, hi in ((0.5, 1.01), (0.3, 0.5), (0.1, 0.3)):
        m = (before >= lo) & (before < hi)
        out["iou_after_by_iou_before"][f"[{lo:g}, {min(hi, 1):g})"] = {
            "n": int(m.sum()), "hit_after": float((after[m] >= 0.5).mean()) if m.any() else None,
            "median_before": float(np.median(before[m])) if m.any() else None,
            "median_after": float(np.median(after[m])) if m.any() else None}
    out["handle_ap"]["detector alone"] = handle_ap(rec, res, None, 0.0, None)
    for lam in a.refine_fractions:
        for nms_iou in (None, a.nms_iou):
            out["handle_ap"][f"alpha {a.alpha:g}, refine {lam:g}, nms {nms_iou}"] = handle_ap(rec, res, a.alpha, lam, nms_iou)
    print(json.dumps(out, indent=1), flush=True)
    return out


def oracle(a, split):
    rec = RS.cache_candidates(split, a.model, a.threads, a.ajar)
    lab = RS.label_candidates(rec)
    for lo in (0.5, 0.4, 0.3, 0.2):
        res = []
        for ip, boxes, scores, iou, g in lab:
            b = boxes.copy()
            if len(g) and len(b):
                u = E.iou_matrix(b, g); j = u.argmax(1)
                m = (u.max(1) >= lo) & (u.max(1) < 0.5)
                b[m] = g[j[m]]
            res.append((np.ones(len(b)), b))
        print(f"oracle on {split}: candidates with IoU in [{lo:g}, 0.5) moved onto their handle: handle AP "
              f"{handle_ap(rec, res, None, 1.0, None):.4f}", flush=True)


def figure(a, split, path):
    """Contact sheet of the first 18 images of `split` (in file order) with a handle candidate of score
    > 0.3 whose best IoU with a labelled handle is in [0.3, 0.5): labelled box green, candidate red,
    IoU and detector score on top. The picture behind the model card's label-convention note."""
    tiles = []
    for ip, boxes, scores, iou, g in RS.label_candidates(RS.cache_candidates(split, a.model, a.threads, a.ajar)):
        if not (len(g) and len(boxes)):
            continue
        u = E.iou_matrix(boxes, g)
        m = np.nonzero((u.max(1) >= 0.3) & (u.max(1) < 0.5) & (scores > 0.3))[0]
        if not len(m):
            continue
        k = m[0]
        b, gg = boxes[k], g[u[k].argmax()]
        cx, cy = 0.5 * (gg[0] + gg[2]), 0.5 * (gg[1] + gg[3])
        side = 1.6 * max(gg[2] - gg[0], gg[3] - gg[1], b[2] - b[0], b[3] - b[1]) + 10
        T = np.array([[160 / side, 0, -160 / side * (cx - side / 2)], [0, 160 / side, -160 / side * (cy - side / 2)]])
        c = cv2.warpAffine(cv2.imread(ip), T, (160, 160), flags=cv2.INTER_LINEAR)
        for bb, col in ((gg, (0, 255, 0)), (b, (0, 0, 255))):
            q = T @ np.array([[bb[0], bb[2]], [bb[1], bb[3]], [1, 1]])
            cv2.rectangle(c, tuple(q[:, 0].astype(int)), tuple(q[:, 1].astype(int)), col, 1)
        cv2.putText(c, f"IoU {u[k].max():.2f} s {scores[k]:.2f}", (2, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
        tiles.append(c)
        if len(tiles) == 18:
            break
    while len(tiles) % 6:
        tiles.append(np.zeros((160, 160, 3), np.uint8))
    sheet = np.vstack([np.hstack(tiles[i:i + 6]) for i in range(0, len(tiles), 6)])
    cv2.imwrite(path, sheet, [cv2.IMWRITE_JPEG_QUALITY, 85])
    print(f"wrote {path} ({len(tiles)} tiles)", flush=True)


def export(a):
    import torch
    model = RS.load_model(a, make_model)
    x = torch.rand(4, 3, a.size, a.size)
    torch.onnx.export(model, x, a.onnx, opset_version=11, input_names=["crops"], output_names=["out"],
                      dynamic_axes={"crops": {0: "n"}, "out": {0: "n"}})
    side = {"what": "second-stage handle refiner (models/tools/train_refiner.py)", "crop_size": a.size,
            "context": a.context, "min_side_px": a.min_side, "alpha": a.alpha, "flip_average": bool(a.flip_average),
            "pad": 114, "rgb": True, "scale": 1 / 255, "input": "crops N x 3 x S x S",
            "output": "out N x 5: p (sigmoid), then the box deltas (labelled - candidate) / side, x1 y1 x2 y2",
            "score": "det_score^(1-alpha) * p^alpha", "refine": True, "nms_iou": a.nms_iou, "opset": 11}
    json.dump(side, open(os.path.splitext(a.onnx)[0] + ".json", "w"), indent=1)
    worst, real, ref = RS.check_opencv(model, a)
    print(f"exported {a.onnx} ({os.path.getsize(a.onnx)} bytes); OpenCV {cv2.__version__} dnn vs PyTorch max abs "
          f"diff {worst:.2e} (random input, batches 1, 7, 64), {real:.2e} on {len(ref)} val crops", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("step", choices=["oracle", "figure", "train", "eval", "export", "all"])
    RS.add_common_args(ap)
    ap.add_argument("--jitter-shift", type=float, default=0.25, help="centre jitter, fraction of the box size")
    ap.add_argument("--jitter-scale", type=float, default=0.3, help="size jitter, log scale")
    ap.add_argument("--cls-iou", type=float, default=0.5, help="classifier positive: IoU >= this with a labelled handle")
    ap.add_argument("--cls-ignore-lo", type=float, default=0.3, help="classifier ignores IoU in [this, cls-iou)")
    ap.add_argument("--reg-iou", type=float, default=0.25, help="box target for candidates with IoU >= this")
    ap.add_argument("--box-weight", type=float, default=5.0)
    ap.add_argument("--l1-beta", type=float, default=0.02, help="smooth L1 beta, in crop sides")
    ap.add_argument("--refine-fractions", default="0,0.25,0.5,1", help="fractions of the predicted deltas applied (eval)")
    ap.add_argument("--nms-iou", type=float, default=0.5, help="NMS over the refined handle boxes (sidecar)")
    ap.add_argument("--ckpt", default=os.path.join(RS.CACHE, "refiner.pt"))
    ap.add_argument("--onnx", default=os.path.join(RS.CACHE, "handle_refiner.onnx"), help="not adopted: outside models/ by default")
    ap.add_argument("--figure", default=os.path.join(HERE, "..", "..", "eval", "figures", "handle_iou_0.3_0.5_val.jpg"))
    a = ap.parse_args()
    a.refine_fractions = [float(x) for x in a.refine_fractions.split(",")]
    if a.step == "oracle":
        oracle(a, a.split)
    if a.step == "figure":
        figure(a, a.split, a.figure)
    RS.run_steps(a, train, evaluate, export)


if __name__ == "__main__":
    sys.exit(main())
