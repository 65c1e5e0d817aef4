#!/usr/bin/python3
"""The tracker and the door axis on many fresh sequences (issue 33, point 1): an evaluation that
cannot be tuned to.

Two fixed seed lists: DEV_SEEDS for making choices, REPORT_SEEDS for the figures that are reported.
**No choice may be made on REPORT_SEEDS** (a change is judged on DEV_SEEDS; the report list is run
after, as it is). Each seed is a fresh `ajar synth --sequence --sensors stereo` sequence with default
options except a mix the renderer offers, fixed by the seed's position in its list: the scene kind
(door, door, cabinet), the distance range (near 0.8–1.5 m, far 1.4–2.5 m); handle type (lever, bar,
knob), colours, camera still or moving, hand occlusions and covered cameras are the renderer's own
draws. Each runs `ajar track` and `ajar axis` with default options and `ajar eval track` on both.

  eval/track_eval.py --ajar build/cli/ajar --set dev          # for choices
  eval/track_eval.py --ajar build/cli/ajar --set report --md eval/sections/31_track_fresh.md

Writes per-seed rows and the distribution over seeds (median, p90, worst), and the pooled errors.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

DEV_SEEDS = list(range(33001, 33021))      # 20 sequences: choices are made here
REPORT_SEEDS = list(range(33101, 33141))   # 40 sequences: reported, never chosen on
KINDS = ["door", "door", "cabinet"]
RANGES = [(0.8, 1.5), (1.4, 2.5)]


def pct(values, q):
    v = sorted(values)
    if not v:
        return float("nan")
    pos = q / 100 * (len(v) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (pos - lo) * (v[hi] - v[lo])


def run_seed(a, seed, i):
    work = Path(a.work) / str(seed)
    kind = KINDS[i % len(KINDS)]
    lo, hi = RANGES[(i // len(KINDS)) % len(RANGES)]
    done = work / "done.json"
    if done.exists() and not a.force:
        return json.loads(done.read_text())
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    subprocess.run([a.ajar, "-q", "synth", "--out", str(work / "seq"), "--frames", str(a.frames), "--sensors", "stereo",
                    "--sequence", "--seed", str(seed), "--kind", kind, "--min-distance-m", str(lo), "--max-distance-m", str(hi)],
                   check=True)
    row = {"seed": seed, "kind": kind, "range_m": [lo, hi]}
    truth = [json.loads(x) for x in (work / "seq" / "truth.jsonl").read_text().splitlines()]
    types = [o.get("type") for o in truth[0]["objects"] if o["class"] == "handle" and o.get("target")]
    row["type"] = types[0] if types else "?"
    cams = [tuple(round(c, 3) for c in t.get("camera_in_world", [0, 0, 0])) for t in truth]
    row["camera"] = "moving" if len(set(cams)) > 1 else "still"
    row["events"] = sum(1 for t in truth if t.get("events"))  # frames with a hand occlusion or covered camera
    for tool in ("track", "axis"):
        out = work / f"{tool}.jsonl"
        subprocess.run([a.ajar, "-q", tool, str(work / "seq" / "frames"), "--out", str(out)], check=False)
        j = work / f"{tool}_eval.json"
        subprocess.run([a.ajar, "-q", "eval", "track", str(out), "--truth", str(work / "seq" / "truth.jsonl"), "--json", str(j)],
                       check=True, stdout=subprocess.DEVNULL)
        e = json.loads(j.read_text())
        row[tool] = {k: e[k] for k in ("frames", "visible", "visible_measured", "visible_measured_fraction", "mp_mm", "mp_gross",
                                       "hinge_direction_deg", "hinge_position_mm")}
        row[tool]["mp_errors"] = [f["mp_mm"] for f in e["per_frame"] if f["mp_mm"] is not None]
        row[tool]["hinge_deg_all"] = [f["hinge_deg"] for f in e["per_frame"] if f["hinge_deg"] is not None]
        row[tool]["hinge_mm_all"] = [f["hinge_mm"] for f in e["per_frame"] if f["hinge_mm"] is not None]
    row["seconds"] = round(time.time() - t0, 1)
    done.write_text(json.dumps(row))
    print(f"seed {seed} ({kind}, {row['type']}, {row['camera']}): track measured "
          f"{row['track']['visible_measured']}/{row['track']['visible']}, M_p median {row['track']['mp_mm']['median']} mm "
          f"[{row['seconds']} s]", file=sys.stderr, flush=True)
    return row


def f(v, d=1):
    return "–" if v is None or v != v else f"{v:.{d}f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ajar", default="build/cli/ajar")
    ap.add_argument("--set", choices=["dev", "report"], required=True)
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--work", default=None, help="default out/eval/track_fresh/<set>")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--force", action="store_true", help="re-run seeds already done")
    ap.add_argument("--md", default="-")
    ap.add_argument("--limit", type=int, default=0, help="only the first N seeds of the list (a smoke test)")
    a = ap.parse_args()
    a.work = a.work or f"out/eval/track_fresh/{a.set}"
    seeds = DEV_SEEDS if a.set == "dev" else REPORT_SEEDS
    if a.limit > 0:
        seeds = seeds[:a.limit]
    with ThreadPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(lambda p: run_seed(a, p[1], p[0]), enumerate(seeds)))
    out = [f"Seeds {seeds[0]}–{seeds[-1]} ({a.set} list, {len(seeds)} sequences of {a.frames} frames; "
           f"`eval/track_eval.py --set {a.set}`). Measured = frames with the target handle visible (> 0.5) on "
           "which the tracker measured it. M_p and hinge errors from `ajar eval track`.", "",
           "| seed | kind | handle | camera | event frames | visible | track: measured | M_p median / p90 mm | > 100 mm | "
           "hinge ° / mm (track) | axis: measured | M_p median mm | hinge ° / mm (axis) |",
           "|---|---|---|---|---:|---:|---:|---|---:|---|---:|---:|---|"]
    for r in rows:
        t, x = r["track"], r["axis"]
        out.append(f"| {r['seed']} | {r['kind']} | {r['type']} | {r['camera']} | {r['events']} | {t['visible']} | "
                   f"{t['visible_measured']} ({f(100 * (t['visible_measured_fraction'] or 0), 0)} %) | "
                   f"{f(t['mp_mm']['median'])} / {f(t['mp_mm']['p90'])} | {t['mp_gross']} | "
                   f"{f(t['hinge_direction_deg']['median'], 2)} / {f(t['hinge_position_mm']['median'], 0)} | "
                   f"{x['visible_measured']} ({f(100 * (x['visible_measured_fraction'] or 0), 0)} %) | {f(x['mp_mm']['median'])} | "
                   f"{f(x['hinge_direction_deg']['median'], 2)} / {f(x['hinge_position_mm']['median'], 0)} |")
    out += ["", "Distribution over the seeds and pooled over their frames (issue 33's targets in brackets):", "",
            "| | track | axis |", "|---|---|---|"]
    def summary(tool):
        fr = [r[tool]["visible_measured_fraction"] for r in rows if r[tool]["visible"] > 0]
        vis = sum(r[tool]["visible"] for r in rows)
        meas = sum(r[tool]["visible_measured"] for r in rows)
        mp = [e for r in rows for e in r[tool]["mp_errors"]]
        hd = [e for r in rows for e in r[tool]["hinge_deg_all"]]
        hm = [e for r in rows for e in r[tool]["hinge_mm_all"]]
        return {"pooled": meas / vis if vis else float("nan"), "seed_median": pct(fr, 50), "seed_p10": pct(fr, 10),
                "seed_worst": min(fr) if fr else float("nan"), "mp_median": pct(mp, 50), "mp_p90": pct(mp, 90),
                "mp_gross": sum(e > 100 for e in mp) / len(mp) if mp else float("nan"), "hd": pct(hd, 50), "hm": pct(hm, 50),
                "hd90": pct(hd, 90), "hm90": pct(hm, 90)}
    s = {t: summary(t) for t in ("track", "axis")}
    def line(label, key, scale=1.0, d=1, unit=""):
        out.append(f"| {label} | {f(scale * s['track'][key], d)}{unit} | {f(scale * s['axis'][key], d)}{unit} |")
    line("measured on visible frames, pooled [≥ 85 %]", "pooled", 100, 0, " %")
    line("per seed: median", "seed_median", 100, 0, " %")
    line("per seed: 10th percentile", "seed_p10", 100, 0, " %")
    line("per seed: worst [≥ 60 % on every seed]", "seed_worst", 100, 0, " %")
    line("M_p error median [≤ 10 mm]", "mp_median", 1, 1, " mm")
    line("M_p error p90 [≤ 40 mm]", "mp_p90", 1, 1, " mm")
    line("measured frames > 100 mm off [≤ 2 %]", "mp_gross", 100, 1, " %")
    line("hinge direction median [≤ 1°]", "hd", 1, 2, "°")
    line("hinge direction p90", "hd90", 1, 2, "°")
    line("hinge position median [≤ 10 mm]", "hm", 1, 0, " mm")
    line("hinge position p90", "hm90", 1, 0, " mm")
    text = "\n".join(out) + "\n"
    if a.md == "-":
        print(text)
    else:
        Path(a.md).write_text(text)
        print(text)
    Path(a.work, "summary.json").write_text(json.dumps({"rows": rows, "summary": s}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
