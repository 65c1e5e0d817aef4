#!/usr/bin/python3
"""The detector's AP-time plot (issue 31) from eval/sections/11_detector_profiles.json, as written by
eval/run_detector_profiles.sh: handle AP@0.5 against the median ms per image, one point per split
(circle = val, square = test) joined by a line; colours from a 20-colour map, so no two configurations
share one; the profiles' configurations labelled on the plot.

  /usr/bin/python3 eval/plot_ap_time.py [--json eval/sections/11_detector_profiles.json]
      [--profiles models/detector_profiles.json] [--out eval/figures/detector_ap_time.png]
"""
import argparse
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default="eval/sections/11_detector_profiles.json")
    ap.add_argument("--profiles", default="models/detector_profiles.json")
    ap.add_argument("--out", default="eval/figures/detector_ap_time.png")
    a = ap.parse_args()
    data = json.load(open(a.json))
    prof = {}
    if os.path.exists(a.profiles):
        for name, p in json.load(open(a.profiles))["profiles"].items():
            prof[(p["model"], int(p.get("tiles", 1)), p.get("rescorer") or "", p.get("engine", "auto"),
                  int(p.get("front_crops", 0)))] = name
    fig, ax = plt.subplots(figsize=(9.5, 5.2))
    cmap = plt.get_cmap("tab20")
    for k, (name, d) in enumerate(data.items()):
        colour = cmap(k % 20)
        pts = [(d[s]["ms"], d[s]["handle"], s) for s in ("val", "test") if s in d]
        for ms, h, s in pts:
            ax.scatter(ms, h, marker="o" if s == "val" else "s", color=colour, s=46, zorder=3,
                       label=name if s == pts[0][2] else None, edgecolors="black", linewidths=0.4)
        if len(pts) == 2:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], color=colour, lw=1.0, zorder=2)
        key = (os.path.basename(d["model"]), int(d["tiles"]), os.path.basename(d["rescorer"] or ""), d["engine"],
               int(d.get("front_crops", 0)))
        if key in prof and pts:
            ax.annotate(f"profile {prof[key]}", (pts[0][0], pts[0][1]), xytext=(6, 6), textcoords="offset points",
                        fontsize=8, fontweight="bold")
    ax.set_xscale("log")
    ticks = [10, 15, 20, 30, 50, 70, 100, 150, 200]
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("median ms per image (ajar detect, threshold 0.25, this 2-core machine)")
    ax.set_ylabel("handle AP@0.5 (threshold 0.01)")
    ax.set_title("DoorDetect: handle AP against time (circle = val, square = test)")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(a.out)


if __name__ == "__main__":
    main()
