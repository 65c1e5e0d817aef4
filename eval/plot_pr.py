#!/usr/bin/python3
"""Precision-recall plots from ajar_eval_detection --json summaries (one per split).

  /usr/bin/python3 eval/plot_pr.py --json out/eval/detection/test.json --json out/eval/detection/val.json \
      --out-dir eval/figures

Writes <out-dir>/detection_pr_<class>.png (every split's curve for that class, AP in the legend,
the VOC interpolated envelope dashed) and <out-dir>/detection_pr_<split>_all.png (all classes of a
split). Prints the written paths.
"""
import argparse
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLOURS = {"door": "#1f77b4", "handle": "#ff7f0e", "cabinet_door": "#2ca02c", "refrigerator_door": "#c02cc0"}
STYLES = ["-", "--", ":", "-."]


def envelope(precision):
    out = list(precision)
    for i in range(len(out) - 2, -1, -1):
        out[i] = max(out[i], out[i + 1])
    return out


def ap_label(ap):
    return "n/a" if ap is None else f"{ap:.3f}"


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--json", action="append", required=True, help="ajar_eval_detection summary (repeat per split)")
    p.add_argument("--out-dir", required=True)
    p.add_argument("--title", default="DoorDetect")
    a = p.parse_args()
    os.makedirs(a.out_dir, exist_ok=True)
    runs = [json.load(open(f)) for f in a.json]
    classes = [c["class"] for c in runs[0]["classes"]]
    written = []
    for ci, cls in enumerate(classes):
        fig, ax = plt.subplots(figsize=(5, 4), dpi=110)
        for ri, run in enumerate(runs):
            c = next(x for x in run["classes"] if x["class"] == cls)
            r, pr = c["curve"]["recall"], c["curve"]["precision"]
            split = run.get("split") or f"run {ri}"
            ls = STYLES[ri % len(STYLES)]
            ax.plot(r, pr, ls, color=COLOURS.get(cls, "k"), alpha=0.45 + 0.55 * (ri == 0), lw=1.6,
                    label=f"{split}: AP@0.5 {ap_label(c['ap'])} ({c['num_truth']} labels)")
            if r:
                ax.plot(r, envelope(pr), ls, color="grey", lw=0.8)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("recall")
        ax.set_ylabel("precision")
        ax.set_title(f"{a.title}: {cls} (grey: VOC envelope)", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
        fig.tight_layout()
        path = os.path.join(a.out_dir, f"detection_pr_{cls}.png")
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    for ri, run in enumerate(runs):
        split = run.get("split") or f"run{ri}"
        fig, ax = plt.subplots(figsize=(5, 4), dpi=110)
        for c in run["classes"]:
            ax.plot(c["curve"]["recall"], c["curve"]["precision"], color=COLOURS.get(c["class"], "k"), lw=1.6,
                    label=f"{c['class']}: {ap_label(c['ap'])}")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("recall")
        ax.set_ylabel("precision")
        m = run.get("map")
        ax.set_title(f"{a.title} {split}: mAP@0.5 {ap_label(m)}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
        fig.tight_layout()
        path = os.path.join(a.out_dir, f"detection_pr_{split}_all.png")
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    print("\n".join(written))


if __name__ == "__main__":
    main()
