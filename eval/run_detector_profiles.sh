#!/usr/bin/env bash
# Detector configurations and profiles (issue 31): for each configuration (model x engine x tiles x
# re-scorer) `ajar detect` on DoorDetect val and test at threshold 0.01, `ajar_eval_detection`
# (handle AP@0.5, mAP, recognition), the median ms per image from `ajar detect`'s own timing
# (decode to JSON, one process per configuration), and the AP-time curve. Choices (which
# configuration becomes which profile) are made on val; test is reported beside it.
# Writes eval/sections/11_detector_profiles.md and eval/figures/detector_ap_time.png.
#   eval/run_detector_profiles.sh [BUILD]
#   env: DOORDETECT, PROFILE_CONFIGS (a file of "name|model|engine|tiles|rescorer" lines; default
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
opencv fp32 512 (reference)|models/handle_detector.onnx|opencv|1|
ort fp32 512|models/handle_detector.onnx|ort|1|
ort int8 512|models/handle_detector_int8.onnx|ort|1|
ort int8 640|models/handle_detector_640_int8.onnx|ort|1|
ort int8 512, 2x2 tiles|models/handle_detector_int8.onnx|ort|2|
ort int8 640, 2x2 tiles|models/handle_detector_640_int8.onnx|ort|2|
ort fp32 512, 2x2 tiles + re-scorer|models/handle_detector.onnx|ort|2|models/handle_rescorer.onnx
ort int8 512, 2x2 tiles + re-scorer|models/handle_detector_int8.onnx|ort|2|models/handle_rescorer.onnx
ort int8 640, 2x2 tiles + re-scorer|models/handle_detector_640_int8.onnx|ort|2|models/handle_rescorer.onnx
EOF
fi

ROWS=()
i=0
while IFS='|' read -r name model engine tiles rescorer; do
  [ -n "$name" ] || continue
  [ -f "$model" ] || { echo "skip '$name': $model absent" >&2; continue; }
  i=$((i + 1))
  for split in $SPLITS; do
    [ -d "$DATA/$split/images" ] || continue
    T="$WORK/c${i}_$split"
    args=(detect "$DATA/$split/images" --model "$model" --engine "$engine" --tiles "$tiles" --threshold 0.01
          --nms-iou 0.5 --max-detections 100)
    [ -n "$rescorer" ] && args+=(--rescorer "$rescorer")
    : > "$T.times"
    for r in $(seq "$REPEATS"); do
      echo "+ $AJAR ${args[*]} --out $T.jsonl" >&2
      "$AJAR" "${args[@]}" --out "$T.jsonl" 2> "$T.log" || true
      grep -o 'median [0-9.]* ms per image' "$T.log" | tail -1 | cut -d' ' -f2 >> "$T.times"
    done
    "$EVAL" --detections "$T.jsonl" --labels "$DATA/$split/labels" --split "$split" --json "$T.json" > /dev/null
    ROWS+=("$name|$model|$engine|$tiles|$rescorer|$split|$T.json|$T.times")
  done
done < "$CONFIGS"

MACHINE="$(nproc) CPU cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'))"
/usr/bin/python3 - "$SECTION" "$MACHINE" "$(cut -d' ' -f1-3 /proc/loadavg)" "${ROWS[@]}" <<'PY'
import json, statistics, sys
section, machine, load, rows = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
data = {}
for r in rows:
    name, model, engine, tiles, rescorer, split, jf, tf = r.split("|")
    j = json.load(open(jf))
    ap = {c["class"]: c["ap"] for c in j["classes"]}
    times = [float(x) for x in open(tf).read().split()]
    data.setdefault(name, {"model": model, "engine": engine, "tiles": tiles, "rescorer": rescorer})[split] = {
        "handle": ap["handle"], "map": j["map"], "recog": j["recognition"]["rate"],
        "ms": statistics.median(times) if times else float("nan")}
splits = [s for s in ("val", "test") if any(s in d for d in data.values())]
out = ["## Detector configurations and profiles (issue 31)", "",
       f"`eval/run_detector_profiles.sh` on {machine}; load average at the end {load}. Each row: `ajar detect "
       "--model M --engine E --tiles N [--rescorer R] --threshold 0.01 --nms-iou 0.5 --max-detections 100` on the "
       "whole split, then `ajar_eval_detection` (AP@0.5 VOC all-point; recognition = top handle box IoU > 0.5 per "
       "image with a handle). ms = the median per image that `ajar detect` reports (decode, pre-processing, "
       "passes, NMS / fusion, re-scoring). Profiles are chosen on val; test is reported, never chosen on.", ""]
hdr = "| configuration | " + " | ".join(f"{s} handle AP | {s} mAP | {s} recognition | {s} ms" for s in splits) + " |"
out += [hdr, "|---|" + "---:|" * (4 * len(splits))]
for name, d in data.items():
    cells = []
    for s in splits:
        v = d.get(s)
        cells += [f"{v['handle']:.3f}", f"{v['map']:.3f}", f"{v['recog']:.3f}", f"{v['ms']:.1f}"] if v else ["–"] * 4
    out.append(f"| {name} | " + " | ".join(cells) + " |")
json.dump(data, open(section.replace(".md", ".json"), "w"), indent=1)
try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    marks = {"val": "o", "test": "s"}
    cmap = plt.get_cmap("tab10")
    for k, (name, d) in enumerate(data.items()):
        for s in splits:
            if s in d:
                ax.scatter(d[s]["ms"], d[s]["handle"], marker=marks[s], color=cmap(k % 10),
                           label=name if s == splits[0] else None, s=40)
        if all(s in d for s in splits) and len(splits) == 2:
            ax.plot([d[s]["ms"] for s in splits], [d[s]["handle"] for s in splits], color=cmap(k % 10), lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("median ms per image (ajar detect, this machine)")
    ax.set_ylabel("handle AP@0.5")
    ax.set_title("Detector: handle AP against time (circle = val, square = test)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    fig.savefig("eval/figures/detector_ap_time.png", dpi=110)
    out += ["", "![handle AP against time](figures/detector_ap_time.png)"]
except Exception as e:  # plots are optional
    out += ["", f"(no plot: {e})"]
open(section, "w").write("\n".join(out) + "\n")
print("\n".join(out))
PY
