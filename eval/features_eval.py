#!/usr/bin/python3
"""Compares `ajar features` output with synthetic truth (issue 5, DESIGN §6).

usage: features_eval.py --truth truth.jsonl --run NAME=features.jsonl [--run ...] --out-md FILE --fig-dir DIR

For every truth handle with a visible box (the frame's target handle by default), the predicted
object with the highest box IoU >= 0.5 is its match. Errors: p1 / p2 in mm, per-axis absolute
error in the truth handle frame (x y z, KMR iiwa Table I), v1 angle, fraction within 2 cm
(lost or unmatched handles count as failures), position NEES against the reported covariance.
"""
import argparse
import json
import math
import os
import re
import sys

import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

CHI2_3_95 = 7.814727903251178


def read_jsonl(path):
    with open(path) as f:
        return [json.loads(l) for l in f if l.strip()]


def stem(p):
    return os.path.splitext(os.path.basename(p))[0]


def iou(a, b):
    ax2, ay2, bx2, by2 = a[0] + a[2], a[1] + a[3], b[0] + b[2], b[1] + b[3]
    iw = max(0.0, min(ax2, bx2) - max(a[0], b[0]))
    ih = max(0.0, min(ay2, by2) - max(a[1], b[1]))
    inter = iw * ih
    u = a[2] * a[3] + b[2] * b[3] - inter
    return inter / u if u > 0 else 0.0


def quat_to_R(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def read_laser_from_camera(rig_path):
    """4x4 laser_from_camera of a rig.yaml (None when absent); a minimal reader of that block."""
    if not rig_path or not os.path.exists(rig_path):
        return None
    text = open(rig_path).read()
    i = text.find("laser_from_camera:")
    if i < 0:
        return None
    j = text.find("data:", i)
    k = text.find("]", j)
    vals = [float(v) for v in text[text.find("[", j) + 1:k].split(",")]
    return np.array(vals).reshape(4, 4)


def crosses_scan_plane(front, L):
    """Whether a truth front's handle-side face spans the laser's scan plane (laser z = 0)."""
    if L is None or not front or not front.get("face_corners"):
        return None
    fc = np.array(front["face_corners"])
    z = (L[:3, :3] @ fc.T).T[:, 2] + L[2, 3]
    return bool(z.min() <= 0.0 <= z.max())


def evaluate(truth, pred, all_handles=False, L=None):
    by_stem = {stem(p["image"]): p for p in pred}
    rows = []
    for t in truth:
        p = by_stem.get(stem(t["image"]))
        objs = (p or {}).get("objects") or []
        for o in t.get("objects") or []:
            if o.get("class") != "handle" or o.get("box") is None:
                continue
            if not all_handles and not o.get("target", False):
                continue
            best, bi = None, 0.5
            for q in objs:
                if q.get("box") is None:
                    continue
                v = iou(o["box"], q["box"])
                if v >= bi:
                    best, bi = q, v
            r = {"scene": (t.get("kind") or (t.get("extra") or {}).get("kind")), "type": o.get("type"), "dist": float(np.linalg.norm(o["p1"])), "matched": best is not None,
                 "measured": best is not None and best.get("status") == "measured", "visible": o.get("visible", 1.0),
                 "frame": t.get("frame"), "reason": (best or {}).get("reason"), "turn_ok": None, "type_ok": None,
                 "truncated": bool(o.get("truncated", False)),
                 "laser_reach": crosses_scan_plane((t.get("objects") or [])[o["front"]] if o.get("front") is not None else None, L)}
            if best is not None:
                r["type_ok"] = best.get("type") == o.get("type")
                if o.get("type") == "lever" and o.get("turn"):
                    r["turn_ok"] = best.get("turn") == o.get("turn")
                if o.get("p1_img") is not None and best.get("p1_img") is not None:
                    r["p1_img_px"] = float(np.linalg.norm(np.subtract(best["p1_img"], o["p1_img"])))
            if r["measured"]:
                p1t, p1e = np.array(o["p1"]), np.array(best["p1"])
                e = p1e - p1t
                r["p1_mm"] = 1000 * float(np.linalg.norm(e))
                R = quat_to_R(o["task_frame"]["orientation"])
                r["axis_mm"] = 1000 * np.abs(R.T @ e)
                if o.get("p2") is not None and best.get("p2") is not None:
                    r["p2_mm"] = 1000 * float(np.linalg.norm(np.subtract(best["p2"], o["p2"])))
                v1t, v1e = np.array(o["v1"]), np.array(best["v1"])
                r["v1_deg"] = math.degrees(math.acos(max(-1.0, min(1.0, float(v1t @ v1e) / np.linalg.norm(v1e)))))
                cov = (best.get("task_frame") or {}).get("covariance")
                if cov is not None:
                    C = np.array(cov).reshape(6, 6)[:3, :3]
                    C = 0.5 * (C + C.T)
                    w, V = np.linalg.eigh(C)
                    w = np.maximum(w, 1e-12)
                    r["nees"] = float(np.sum((V.T @ e) ** 2 / w))
            rows.append(r)
    return rows


def summary(rows):
    n = len(rows)
    meas = [r for r in rows if r["measured"]]
    p1 = np.array([r["p1_mm"] for r in meas]) if meas else np.zeros(0)
    p2 = np.array([r["p2_mm"] for r in meas if "p2_mm" in r])
    ax = np.array([r["axis_mm"] for r in meas]) if meas else np.zeros((0, 3))
    v1 = np.array([r["v1_deg"] for r in meas]) if meas else np.zeros(0)
    nees = np.array([r["nees"] for r in meas if "nees" in r])
    turn = [r["turn_ok"] for r in rows if r["turn_ok"] is not None]
    typ = [r["type_ok"] for r in rows if r["type_ok"] is not None]
    px = np.array([r["p1_img_px"] for r in rows if "p1_img_px" in r])

    def stats(a):
        return (float(np.median(a)), float(np.mean(a)), float(np.percentile(a, 95))) if len(a) else (float("nan"),) * 3
    return {
        "n": n, "matched": sum(r["matched"] for r in rows), "measured": len(meas),
        "p1": stats(p1), "p2": stats(p2), "p2_n": len(p2),
        "mae_xyz": tuple(ax.mean(axis=0)) if len(ax) else (float("nan"),) * 3,
        "within_2cm": float(np.sum(p1 < 20.0)) / n if n else float("nan"),
        "within_2cm_measured": float(np.mean(p1 < 20.0)) if len(p1) else float("nan"),
        "v1": stats(v1),
        "nees_mean": float(np.mean(nees)) if len(nees) else float("nan"),
        "nees_in95": float(np.mean(nees < CHI2_3_95)) if len(nees) else float("nan"),
        "turn_acc": float(np.mean(turn)) if turn else float("nan"), "turn_n": len(turn),
        "type_acc": float(np.mean(typ)) if typ else float("nan"),
        "p1_img_px": stats(px),
        "within_2cm_matched": (float(np.sum(p1 < 20.0)) / sum(r["matched"] for r in rows)) if any(r["matched"] for r in rows) else float("nan"),
    }


def coverage_row(name, rows):
    """Within-2-cm rates over all targets, matched, measured, not truncated and laser-reachable."""
    def rate(sel):
        ok = sum(1 for r in sel if r["measured"] and r.get("p1_mm", 1e9) < 20.0)
        return f"{fmt(100 * ok / len(sel))} % ({ok}/{len(sel)})" if sel else "n/a"
    n = len(rows)
    matched = [r for r in rows if r["matched"]]
    meas = [r for r in rows if r["measured"]]
    nt = [r for r in rows if not r["truncated"]]
    fv = [r for r in rows if r["visible"] is not None and r["visible"] >= 0.99]
    reach = [r for r in rows if r["laser_reach"]]
    reach_nt = [r for r in reach if not r["truncated"]]
    cov = f"{fmt(100 * len(reach) / n)} %" if n and any(r["laser_reach"] is not None for r in rows) else "n/a"
    nees = np.array([r["nees"] for r in reach if r["measured"] and "nees" in r])
    nees_s = f"{fmt(float(np.mean(nees)), 2)} / {fmt(100 * float(np.mean(nees < CHI2_3_95)))} %" if len(nees) else "n/a"
    return (f"| {name} | {rate(rows)} | {fmt(100 * len(matched) / n) if n else 'n/a'} % | {rate(matched)} | {rate(meas)} | "
            f"{rate(nt)} | {rate(fv)} | {rate(reach)} | {rate(reach_nt)} | {cov} | {nees_s} |")


def fmt(x, d=1):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{d}f}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--truth", required=True)
    ap.add_argument("--run", action="append", default=[], help="NAME=features.jsonl")
    ap.add_argument("--out-md", required=True)
    ap.add_argument("--fig-dir", required=True)
    ap.add_argument("--fig-rel", default=None, help="figure folder as linked from the markdown")
    ap.add_argument("--all-handles", action="store_true", help="every visible handle, not only the target")
    ap.add_argument("--json", default=None)
    ap.add_argument("--rig", default=None, help="rig.yaml (laser_from_camera) for the scan-plane coverage")
    a = ap.parse_args()
    truth = read_jsonl(a.truth)
    L = read_laser_from_camera(a.rig)
    os.makedirs(a.fig_dir, exist_ok=True)
    rel = a.fig_rel or a.fig_dir
    results, rows_by = {}, {}
    for spec in a.run:
        name, path = spec.split("=", 1)
        if not os.path.exists(path):
            print(f"features_eval: {path} missing, skipping {name}", file=sys.stderr)
            continue
        rows = evaluate(truth, read_jsonl(path), a.all_handles, L)
        rows_by[name] = rows
        results[name] = summary(rows)
        results[name]["by_type"] = {t: summary([r for r in rows if r["type"] == t]) for t in ("lever", "knob", "bar")}
        results[name]["by_scene"] = {k: summary([r for r in rows if r["scene"] == k]) for k in ("door", "cabinet", "drawer")}
    md = []
    md.append("| run | handles | measured | p1 median / mean / p95 (mm) | p2 median / mean / p95 (mm) | MAE x / y / z (mm) | within 2 cm | v1 median / mean / p95 (°) | NEES mean (3) | in 95 % ellipsoid |")
    md.append("|---|---|---|---|---|---|---|---|---|---|")
    for name, s in results.items():
        md.append(f"| {name} | {s['n']} | {s['measured']} | {fmt(s['p1'][0])} / {fmt(s['p1'][1])} / {fmt(s['p1'][2])} | "
                  f"{fmt(s['p2'][0])} / {fmt(s['p2'][1])} / {fmt(s['p2'][2])} | "
                  f"{fmt(s['mae_xyz'][0])} / {fmt(s['mae_xyz'][1])} / {fmt(s['mae_xyz'][2])} | "
                  f"{fmt(100 * s['within_2cm'])} % | {fmt(s['v1'][0], 2)} / {fmt(s['v1'][1], 2)} / {fmt(s['v1'][2], 2)} | "
                  f"{fmt(s['nees_mean'], 2)} | {fmt(100 * s['nees_in95'])} % |")
    md.append("")
    md.append("Within 2 cm over different sets of target handles (misses count in every set; \"matched\": a box with IoU ≥ 0.5 "
              "to the truth box, i.e. the detection recall for detector boxes; \"not truncated\": the handle's projection does "
              "not reach past the image border (truth `truncated`); \"fully visible\": truth `visible` ≥ 0.99 (visible pixels over "
              "the pixels the handle would cover with no occluder and an unbounded image, so both border truncation and "
              "occlusion lower it); \"front crosses the scan plane\": the truth front's face spans the laser's "
              "horizontal scan plane, the handles a 2D laser can measure at all, with their share of all targets; \"… and not "
              "truncated\": of those, the handles not cut by the image border):")
    md.append("")
    md.append("| run | all targets | matched (recall) | of matched | of measured | not truncated | fully visible | front crosses the scan plane | … and not truncated | scan-plane coverage | NEES mean / in 95 % there |")
    md.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, rows in rows_by.items():
        md.append(coverage_row(name, rows))
    md.append("")
    # The laser's two populations, each with its denominator stated (a horizontal 2D scan can only
    # measure fronts that cross its plane; the target is checked on both).
    laser_rows = [(n, r) for n, r in rows_by.items() if n.startswith("laser")]
    if laser_rows and any(x["laser_reach"] is not None for _, r in laser_rows for x in r):
        md.append("Laser runs by population (within 2 cm; the denominator of each cell is stated: \"all targets\" = every "
                  "target handle, \"crossing\" = targets whose truth front spans the laser's scan plane, the only ones a 2D "
                  "laser can measure; \"not crossing\": how many of those fronts still got a laser frame instead of "
                  "`lost`, and how many of these are within 2 cm):")
        md.append("")
        md.append("| run | within 2 cm, all targets | within 2 cm, fronts crossing the scan plane | fronts not crossing: measured / within 2 cm / of |")
        md.append("|---|---|---|---|")
        for name, rows in laser_rows:
            ok = lambda r: r["measured"] and r.get("p1_mm", 1e9) < 20.0
            cr = [r for r in rows if r["laser_reach"]]
            nc = [r for r in rows if r["laser_reach"] is False]
            n_ok, c = sum(map(ok, rows)), sum(map(ok, cr))
            md.append(f"| {name} | {fmt(100 * n_ok / len(rows))} % ({n_ok}/{len(rows)}) | "
                      f"{fmt(100 * c / len(cr)) if cr else 'n/a'} % ({c}/{len(cr)}) | "
                      f"{sum(r['measured'] for r in nc)} / {sum(map(ok, nc))} / {len(nc)} |")
        md.append("")
    md.append("Per handle type (p1 mean mm, MAE x / y / z mm, within 2 cm, turn accuracy for levers, type inferred correctly):")
    md.append("")
    md.append("| run | type | handles | p1 mean | MAE x / y / z | within 2 cm | turn acc. | type acc. | p1_img error median (px) |")
    md.append("|---|---|---|---|---|---|---|---|---|")
    for name, s in results.items():
        for t, b in s["by_type"].items():
            if b["n"] == 0:
                continue
            md.append(f"| {name} | {t} | {b['n']} | {fmt(b['p1'][1])} | {fmt(b['mae_xyz'][0])} / {fmt(b['mae_xyz'][1])} / "
                      f"{fmt(b['mae_xyz'][2])} | {fmt(100 * b['within_2cm'])} % | "
                      f"{fmt(100 * b['turn_acc']) + ' %' if b['turn_n'] else 'n/a'} | {fmt(100 * b['type_acc'])} % | "
                      f"{fmt(b['p1_img_px'][0])} |")
    md.append("")
    md.append("Per scene kind:")
    md.append("")
    md.append("| run | scene | handles | measured | p1 median / mean (mm) | MAE x / y / z (mm) | within 2 cm | v1 median (°) |")
    md.append("|---|---|---|---|---|---|---|---|")
    for name, s in results.items():
        for k, b in s["by_scene"].items():
            if b["n"] == 0:
                continue
            md.append(f"| {name} | {k} | {b['n']} | {b['measured']} | {fmt(b['p1'][0])} / {fmt(b['p1'][1])} | "
                      f"{fmt(b['mae_xyz'][0])} / {fmt(b['mae_xyz'][1])} / {fmt(b['mae_xyz'][2])} | "
                      f"{fmt(100 * b['within_2cm'])} % | {fmt(b['v1'][0], 2)} |")
    md.append("")
    # Failure reasons.
    for name, rows in rows_by.items():
        reasons = {}
        for r in rows:
            if not r["measured"]:
                key = (r["reason"] or ("unmatched" if not r["matched"] else "?")).split(" (")[0]
                key = re.sub(r"\d+(\.\d+)?", "N", key).strip()  # group "has 1 points" with "has 0 points"
                reasons[key] = reasons.get(key, 0) + 1
        if reasons:
            md.append(f"Not measured in `{name}`: " + "; ".join(f"{k} ({v})" for k, v in sorted(reasons.items(), key=lambda kv: -kv[1])) + ".")
            md.append("")
    # Plots. Up to ~14 runs: every run gets its own colour + line-style pair (Okabe-Ito colours,
    # solid / dashed), cumulative curves instead of overlapping step histograms, binned medians
    # instead of a scatter, and the legend beside the axes instead of over the data.
    okabe = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000"]
    styles = [(okabe[i % 7], "-" if i < 7 else "--") for i in range(64)]
    if rows_by:
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.6))
        for k, (name, rows) in enumerate(rows_by.items()):
            e = np.sort(np.array([r["p1_mm"] for r in rows if r["measured"]]))
            d = np.array([r["dist"] for r in rows if r["measured"]])
            if len(e) == 0:
                continue
            col, ls = styles[k]
            # CDF over all targets: lost handles keep the curve below 1.
            axes[0].step(np.concatenate([[0], e]), np.arange(len(e) + 1) / max(1, len(rows)), where="post", color=col, ls=ls, lw=1.4, label=name)
            ee = np.array([r["p1_mm"] for r in rows if r["measured"]])
            bins = np.linspace(0.5, 2.75, 10)
            mid, med = [], []
            for lo, hi in zip(bins[:-1], bins[1:]):
                sel = ee[(d >= lo) & (d < hi)]
                if len(sel) >= 3:
                    mid.append(0.5 * (lo + hi))
                    med.append(np.median(sel))
            axes[1].plot(mid, med, color=col, ls=ls, lw=1.4, marker="o", ms=3, label=name)
        axes[0].axvline(20, color="k", ls=":", lw=0.8)
        axes[0].set_xlim(0, 60)
        axes[0].set_ylim(0, 1)
        axes[0].set_xlabel("p1 error (mm)")
        axes[0].set_ylabel("fraction of target handles (lost = never)")
        axes[1].axhline(20, color="k", ls=":", lw=0.8)
        axes[1].set_xlabel("camera-to-p1 distance (m)")
        axes[1].set_ylabel("median p1 error (mm), 0.25 m bins")
        axes[1].set_yscale("log")
        axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
        fig.tight_layout()
        fig.savefig(os.path.join(a.fig_dir, "features_p1_error.png"), dpi=110)
        plt.close(fig)
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
        for k, lab in enumerate("xyz"):
            for j, (name, rows) in enumerate(rows_by.items()):
                e = np.sort(np.array([r["axis_mm"][k] for r in rows if r["measured"]]))
                if len(e):
                    col, ls = styles[j]
                    axes[k].step(np.concatenate([[0], e]), np.arange(len(e) + 1) / max(1, len(rows)), where="post", color=col, ls=ls, lw=1.2, label=name)
            axes[k].set_xlim(0, 30)
            axes[k].set_xlabel(f"|error| along handle-frame {lab} (mm)")
        axes[0].set_ylabel("fraction of target handles")
        axes[2].legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
        fig.tight_layout()
        fig.savefig(os.path.join(a.fig_dir, "features_axis_error.png"), dpi=110)
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(9, 3.8))
        for j, (name, rows) in enumerate(rows_by.items()):
            e = np.sort(np.array([r["v1_deg"] for r in rows if r["measured"]]))
            if len(e):
                col, ls = styles[j]
                ax.step(np.concatenate([[0], e]), np.arange(len(e) + 1) / max(1, len(rows)), where="post", color=col, ls=ls, lw=1.2, label=name)
        ax.set_xlim(0, 10)
        ax.set_xlabel("v1 angle error (°)")
        ax.set_ylabel("fraction of target handles")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
        fig.tight_layout()
        fig.savefig(os.path.join(a.fig_dir, "features_v1_error.png"), dpi=110)
        plt.close(fig)
        md.append(f"![p1 error: cumulative distribution, and median by distance]({rel}/features_p1_error.png)")
        md.append(f"![per-axis error in the handle frame]({rel}/features_axis_error.png)")
        md.append(f"![v1 angle error]({rel}/features_v1_error.png)")
        md.append("")
    with open(a.out_md, "w") as f:
        f.write("\n".join(md) + "\n")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({k: {kk: vv for kk, vv in v.items()} for k, v in results.items()}, f, indent=1, default=float)
    print("\n".join(md))


if __name__ == "__main__":
    main()
