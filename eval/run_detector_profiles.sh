#!/usr/bin/env bash
# Detector configurations and profiles (issue 31): for each configuration (model x engine x tiles x
# re-scorer) `ajar detect` on DoorDetect val and test at threshold 0.01, `ajar_eval_detection`
# (handle AP@0.5, mAP, recognition), the median ms per image from `ajar detect`'s own timing in a
# second run at the CLI's default threshold 0.25 (what a user runs: decode to JSON, one process per
# configuration; at 0.01 the re-scorer has ~60 boxes per image to classify), and the AP-time curve. Choices (which
# configuration becomes which profile) are made on val; test is reported beside it.
# Writes eval/sections/11_detector_profiles.md and eval/figures/detector_ap_time.png.
#   eval/run_detector_profiles.sh [BUILD]
#   env: DOORDETECT, PROFILE_CONFIGS (a file of "name|model|engine|tiles|rescorer[|front crops]" lines; default
#        the built-in list below), PROFILE_SPLITS (default "val test"), PROFILE_REPEATS (timing runs
#        per configuration and split, default 1; the median of the per-run medians is reported)
set -euo pipefail
BUILD=${1:-build}
cd "$(dirname "$0")/.."
AJAR="$BUILD/cli/ajar"
EVAL="$BUILD/eval/ajar_eval_detection"
DATA=${DOORDETECT:-../shared/datasets/doordetect}
SPLITS=${PROFILE_SPLITS:-val test}
REPEATS=${PROFILE_REPEATS:-1}
WORK=out/eval/profiles
SECTION=eval/sections/11_detector_profiles.md
mkdir -p "$WORK" eval/sections eval/figures
[ -d "$DATA" ] || { printf '## Detector profiles (issue 31)\n\nNot run: %s is absent.\n' "$DATA" > "$SECTION"; exit 0; }
for exe in "$AJAR" "$EVAL"; do [ -x "$exe" ] || { echo "missing $exe: build first (make build)" >&2; exit 2; }; done

CONFIGS=${PROFILE_CONFIGS:-$WORK/configs.txt}
if [ -z "${PROFILE_CONFIGS:-}" ]; then
  cat > "$CONFIGS" <<'EOF'
stage 1: opencv fp32 512 (reference)|models/handle_detector.onnx|opencv|1|
stage 1: ort fp32 512|models/handle_detector.onnx|ort|1|
stage 1: ort int8 512|models/handle_detector_int8.onnx|ort|1|
stage 2 (multi-scale): ort fp32 512|models/handle_detector_ms.onnx|ort|1|
stage 2 (multi-scale): ort int8 512|models/handle_detector_ms_int8.onnx|ort|1|
stage 2 (multi-scale): ort int8 640|models/handle_detector_ms_640_int8.onnx|ort|1|
stage 2 (multi-scale): ort int8 512, 2x2 tiles|models/handle_detector_ms_int8.onnx|ort|2|
stage 2 (multi-scale): ort int8 512, 2x2 tiles + re-scorer|models/handle_detector_ms_int8.onnx|ort|2|models/handle_rescorer.onnx
stage 2 (multi-scale): ort fp32 512, 2x2 tiles + re-scorer|models/handle_detector_ms.onnx|ort|2|models/handle_rescorer.onnx
stage 1: ort int8 512, 1 front crop|models/handle_detector_int8.onnx|ort|1||1
stage 2 (multi-scale): ort int8 512, 2 front crops|models/handle_detector_ms_int8.onnx|ort|1||2
stage 2 (multi-scale): ort int8 640, 1 front crop|models/handle_detector_ms_640_int8.onnx|ort|1||1
stage 2 (multi-scale): ort int8 640, 2 front crops|models/handle_detector_ms_640_int8.onnx|ort|1||2
stage 2 (multi-scale): ort int8 640, 4 front crops|models/handle_detector_ms_640_int8.onnx|ort|1||4
stage 2 (multi-scale): ort int8 640, 2 front crops + re-scorer|models/handle_detector_ms_640_int8.onnx|ort|1|models/handle_rescorer.onnx|2
stage 2 (multi-scale): ort int8 512, 2x2 tiles + 2 front crops + re-scorer|models/handle_detector_ms_int8.onnx|ort|2|models/handle_rescorer.onnx|2
EOF
fi

ROWS=()
i=0
while IFS='|' read -r name model engine tiles rescorer fronts; do
  fronts=${fronts:-0}
  [ -n "$name" ] || continue
  [ -f "$model" ] || { echo "skip '$name': $model absent" >&2; continue; }
  i=$((i + 1))
  for split in $SPLITS; do
    [ -d "$DATA/$split/images" ] || continue
    T="$WORK/c${i}_$split"
    args=(detect "$DATA/$split/images" --model "$model" --engine "$engine" --tiles "$tiles" --front-crops "$fronts"
          --nms-iou 0.5 --max-detections 100)
    [ -n "$rescorer" ] && args+=(--rescorer "$rescorer")
    echo "+ $AJAR ${args[*]} --threshold 0.01 --out $T.jsonl" >&2
    "$AJAR" "${args[@]}" --threshold 0.01 --out "$T.jsonl" 2> "$T.log" || true
    grep -o 'median [0-9.]* ms per image' "$T.log" | tail -1 | cut -d' ' -f2 > "$T.times_low"
    : > "$T.times"
    for r in $(seq "$REPEATS"); do  # timing at the default threshold
      "$AJAR" "${args[@]}" --threshold 0.25 --out /dev/null 2> "$T.timing.log" || true
      grep -o 'median [0-9.]* ms per image' "$T.timing.log" | tail -1 | cut -d' ' -f2 >> "$T.times"
    done
    "$EVAL" --detections "$T.jsonl" --labels "$DATA/$split/labels" --split "$split" --json "$T.json" > /dev/null
    ROWS+=("$name|$model|$engine|$tiles|$rescorer|$split|$T.json|$T.times|$fronts")
  done
done < "$CONFIGS"

MACHINE="$(nproc) CPU cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'))"
/usr/bin/python3 - "$SECTION" "$MACHINE" "$(cut -d' ' -f1-3 /proc/loadavg)" "${ROWS[@]}" <<'PY'
import json, statistics, sys
section, machine, load, rows = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
data = {}
for r in rows:
    name, model, engine, tiles, rescorer, split, jf, tf, fronts = r.split("|")
    j = json.load(open(jf))
    ap = {c["class"]: c["ap"] for c in j["classes"]}
    times = [float(x) for x in open(tf).read().split()]
    low = [float(x) for x in open(tf + "_low").read().split()]
    data.setdefault(name, {"model": model, "engine": engine, "tiles": tiles, "rescorer": rescorer, "front_crops": int(fronts)})[split] = {
        "handle": ap["handle"], "map": j["map"], "recog": j["recognition"]["rate"],
        "ms": statistics.median(times) if times else float("nan"),
        "ms_at_0.01": low[0] if low else float("nan")}
splits = [s for s in ("val", "test") if any(s in d for d in data.values())]
out = ["## Detector configurations and profiles (issue 31)", "",
       f"`eval/run_detector_profiles.sh` on {machine}; load average at the end {load}. Each row: `ajar detect "
       "--model M --engine E --tiles N --front-crops F [--rescorer R] --nms-iou 0.5 --max-detections 100 --threshold 0.01` on the "
       "whole split, then `ajar_eval_detection` (AP@0.5 VOC all-point; recognition = top handle box IoU > 0.5 per "
       "image with a handle). ms = the median per image that `ajar detect` reports (decode, pre-processing, "
       "passes, NMS / fusion, re-scoring) in a separate run at the CLI's default threshold 0.25, the median of "
       f"{len(open(rows[0].split('|')[7]).read().split()) if rows else 0} run(s); the AP run's own time (threshold 0.01) is "
       "`ms_at_0.01` in `11_detector_profiles.json` beside this section. Profiles are chosen on val; test is reported, never chosen on.", ""]
hdr = "| configuration | " + " | ".join(f"{s} handle AP | {s} mAP | {s} recognition | {s} ms" for s in splits) + " |"
out += [hdr, "|---|" + "---:|" * (4 * len(splits))]
for name, d in data.items():
    cells = []
    for s in splits:
        v = d.get(s)
        cells += [f"{v['handle']:.3f}", f"{v['map']:.3f}", f"{v['recog']:.3f}", f"{v['ms']:.1f}"] if v else ["–"] * 4
    out.append(f"| {name} | " + " | ".join(cells) + " |")
json.dump(data, open(section.replace(".md", ".json"), "w"), indent=1)
# The profiles of models/detector_profiles.json against the rows measured here (same model, tiles and
# re-scorer), with issue 31's targets.
import os
targets = {"fast": (0.35, 0.50, 12.0), "default": (0.50, 0.60, 30.0), "accurate": (0.60, 0.62, 150.0)}
try:
    prof = json.load(open("models/detector_profiles.json"))["profiles"]
except Exception:
    prof = {}
rows_p = []
for pname, pv in prof.items():
    for name, d in data.items():
        if os.path.basename(d["model"]) == pv["model"] and int(d["tiles"]) == int(pv.get("tiles", 1)) and \
                int(d.get("front_crops", 0)) == int(pv.get("front_crops", 0)) and \
                os.path.basename(d["rescorer"] or "") == (pv.get("rescorer") or "") and d["engine"] == pv.get("engine", "auto"):
            t = targets.get(pname)
            v, te = d.get("val"), d.get("test")
            if not (v and te):
                continue
            def verdict(x, goal, higher=True):
                ok = x >= goal if higher else x <= goal
                return "met" if ok else f"missed by {abs(x - goal):.3f}" if higher else f"missed by {x - goal:.1f} ms"
            tt = (f"handle AP ≥ {t[0]}: {verdict(te['handle'], t[0])}; mAP ≥ {t[1]}: {verdict(te['map'], t[1])}; "
                  f"≤ {t[2]:.0f} ms: {verdict(te['ms'], t[2], False)}") if t else "–"
            rows_p.append(f"| `{pname}` | {name} | {v['handle']:.3f} / {v['map']:.3f} | {te['handle']:.3f} / {te['map']:.3f} | "
                          f"{te['recog']:.3f} | {te['ms']:.1f} | {tt} |")
            break
# Hand-written notes on this table (what the rows are, what was chosen on which split), kept in
# eval/notes/ so that a re-run does not lose them.
notes_file = "eval/notes/11_detector_profiles.md"
if os.path.exists(notes_file):
    out += [""] + [l for l in open(notes_file).read().rstrip().splitlines() if not l.startswith("<!--")]
if rows_p:
    out += ["", "Profiles (`models/detector_profiles.json`), chosen on **val** by a rule fixed before the runs: per target "
            "time (12 / 30 / 150 ms) the configuration with the highest val handle AP that meets it (`fast`: none is at "
            "12 ms, so the fastest one-pass configuration with the higher val handle AP). Targets are issue 31's, judged on test:", "",
            "| profile | configuration | val handle AP / mAP | test handle AP / mAP | test recognition | test ms | targets (test) |",
            "|---|---|---|---|---:|---:|---|"] + rows_p
import subprocess
r = subprocess.run(["/usr/bin/python3", "eval/plot_ap_time.py", "--json", section.replace(".md", ".json")],
                   capture_output=True, text=True)
out += ["", "![handle AP against time](figures/detector_ap_time.png)" if r.returncode == 0 else
        f"(no plot: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else 'plot_ap_time.py failed'})"]
open(section, "w").write("\n".join(out) + "\n")
print("\n".join(out))
PY
