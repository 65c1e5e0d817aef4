#!/usr/bin/env bash
# Detection evaluation (issue 4, DESIGN §6): `ajar detect` with the committed model on DoorDetect
# test and val, `ajar_eval_detection` (per-class AP@0.5 VOC all-point, mAP, recognition rate,
# detection rate), precision-recall plots and the detector benchmark. Writes
# eval/sections/10_detection.md and eval/figures/detection_pr_*.png; scripts/eval.sh joins the
# sections into eval/report.md.
#   eval/run_detection.sh [BUILD]
#   env: DOORDETECT (default ../shared/datasets/doordetect), AJAR_EVAL_MODEL (default
#        models/handle_detector.onnx), DETECTION_EVAL_SPLITS (default "test val")
set -euo pipefail
BUILD=${1:-build}
cd "$(dirname "$0")/.."
AJAR="$BUILD/cli/ajar"
EVAL="$BUILD/eval/ajar_eval_detection"
BENCH="$BUILD/bench/ajar_bench"
DATA=${DOORDETECT:-../shared/datasets/doordetect}
MODEL=${AJAR_EVAL_MODEL:-models/handle_detector.onnx}
RESCORER=${AJAR_EVAL_RESCORER:-models/handle_rescorer.onnx}  # the optional re-scorer row; absent = no row
SPLITS=${DETECTION_EVAL_SPLITS:-test val}
WORK=out/eval/detection
SECTION=eval/sections/10_detection.md
FIG=eval/figures
THRESH=0.01   # low: AP integrates over the whole ranking
NMS_IOU=0.5
MAX_DET=100
OPERATING=0.25  # the CLI default threshold: the operating point of the detection rate
mkdir -p "$WORK" eval/sections "$FIG"
CMDS=()
run() { CMDS+=("$*"); echo "+ $*" >&2; "$@"; }
MACHINE="$(uname -srm); $(nproc) CPU cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'))"

skip() {
  { echo "## Detection (issue 4)"; echo; echo "Not run: $1"; echo; } > "$SECTION"
  echo "detection eval skipped: $1" >&2
  exit 0
}
[ -d "$DATA" ] || skip "the DoorDetect dataset is absent (\`$DATA\`; it lives in ../shared, outside the repository)."
[ -f "$MODEL" ] || skip "the detector model \`$MODEL\` is absent (\`make model\` trains it)."
for exe in "$AJAR" "$EVAL"; do [ -x "$exe" ] || { echo "missing $exe: build first (make build)" >&2; exit 2; }; done

SPLIT_MD=""
JSONS=()
for split in $SPLITS; do
  [ -d "$DATA/$split/images" ] || { echo "no $DATA/$split/images, skipping $split" >&2; continue; }
  run "$AJAR" detect "$DATA/$split/images" --model "$MODEL" --threshold "$THRESH" --nms-iou "$NMS_IOU" \
    --max-detections "$MAX_DET" --out "$WORK/$split.jsonl" 2> "$WORK/$split.log" || true
  TIMING=$(grep '^detect: .*images/s' "$WORK/$split.log" | tail -1 | sed 's/^detect: //')
  run "$EVAL" --detections "$WORK/$split.jsonl" --labels "$DATA/$split/labels" --split "$split" \
    --operating-threshold "$OPERATING" --json "$WORK/$split.json" --md "$WORK/$split.md" > /dev/null
  JSONS+=(--json "$WORK/$split.json")
  SPLIT_MD+=$'\n'"### DoorDetect \`$split\` ($(/usr/bin/python3 -c "import json,sys;d=json.load(open(sys.argv[1]));print(d['images'],'images,',d['failed_inputs'],'failed')" "$WORK/$split.json"))"$'\n\n'
  SPLIT_MD+="$(cat "$WORK/$split.md")"$'\n\n'"\`ajar detect\` on this split: $TIMING."$'\n'
done
[ ${#JSONS[@]} -gt 0 ] || skip "no split of $DATA has an images/ folder."

# Tiled inference (DetectorOptions::tiles_per_side): the same model, handles also taken from
# TILES x TILES overlapping magnified tiles; compared with the full-image pass on every split.
TILES=${DETECTION_TILES:-2}
TILE_MD=""
if [ "$TILES" -gt 1 ]; then
  TJ=()
  for split in $SPLITS; do
    [ -d "$DATA/$split/images" ] || continue
    TJ+=("$split" "-" "$WORK/$split.json" "$WORK/$split.log")
    MERGES="nms fusion"
    [ -f "$RESCORER" ] && MERGES+=" rescore"  # fusion + the second-stage handle re-scorer (optional)
    for merge in $MERGES; do  # fusion = the default (DetectorOptions::tile_merge)
      T="$WORK/${split}_tiles${TILES}_$merge"
      EXTRA=(--tile-merge "$merge")
      [ "$merge" = rescore ] && EXTRA=(--tile-merge fusion --rescorer "$RESCORER")
      run "$AJAR" detect "$DATA/$split/images" --model "$MODEL" --threshold "$THRESH" --nms-iou "$NMS_IOU" \
        --max-detections "$MAX_DET" --tiles "$TILES" "${EXTRA[@]}" --out "$T.jsonl" 2> "$T.log" || true
      run "$EVAL" --detections "$T.jsonl" --labels "$DATA/$split/labels" --split "$split" \
        --operating-threshold "$OPERATING" --json "$T.json" --md "$T.md" > /dev/null
      TJ+=("$split" "$merge" "$T.json" "$T.log")
    done
  done
  TILE_MD=$(/usr/bin/python3 - "$TILES" "${TJ[@]}" <<'PY'
import json, re, sys
n = int(sys.argv[1]); a = sys.argv[2:]
print(f"| split | passes | handle boxes merged by | door | handle | cabinet_door | refrigerator_door | mAP | handle max recall | recognition | median ms/image (ajar detect) |")
print("|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
for i in range(0, len(a), 4):
    split, merge, jf, lf = a[i:i + 4]
    passes = 1 if merge == "-" else 1 + n * n
    how = {"-": "NMS (one pass)", "nms": "NMS", "fusion": "box fusion (default)",
           "rescore": "box fusion + re-scorer (`--rescorer`)"}[merge]
    j = json.load(open(jf))
    ap = {c["class"]: c for c in j["classes"]}
    m = re.search(r"median ([0-9.]+) ms per image", open(lf).read())
    rs = re.search(r"re-score ([0-9.]+) ms", open(lf).read())
    print(f"| {split} | {passes} | {how} | " + " | ".join(f"{ap[c]['ap']:.3f}" for c in ("door", "handle", "cabinet_door", "refrigerator_door"))
          + f" | **{j['map']:.3f}** | {ap['handle']['max_recall']:.3f} | {j['recognition']['rate']:.3f} | {m.group(1) if m else '?'}"
          + (f" (re-score {rs.group(1)})" if rs else "") + " |")
PY
)
fi

PLOTS=""
if /usr/bin/python3 -c "import matplotlib" 2>/dev/null; then
  run /usr/bin/python3 eval/plot_pr.py "${JSONS[@]}" --out-dir "$FIG" > "$WORK/plots.txt"
  PLOT_CMD="${CMDS[-1]}"
  PLOTS=$(sed "s|^$FIG/|figures/|" "$WORK/plots.txt" | while read -r f; do echo "![$(basename "$f" .png)]($f)"; done)
else
  PLOTS="(matplotlib missing: no plots)"
  PLOT_CMD="-"
fi

BENCH_MD="(benchmark not built: \`make bench\` builds $BENCH)"
if [ -x "$BENCH" ]; then
  LOAD_BEFORE=$(cut -d' ' -f1-3 /proc/loadavg)
  export AJAR_MODEL_DIR="$(cd "$(dirname "$MODEL")" && pwd)"  # the bench's model: $AJAR_MODEL_DIR/handle_detector.onnx
  run "$BENCH" --benchmark_filter='BM_(Detect_Committed|DnnForward_Committed|Preprocess|Postprocess)' \
    --benchmark_repetitions=5 --benchmark_report_aggregates_only=true --benchmark_format=json \
    --benchmark_out="$WORK/bench.json" > /dev/null 2>&1 || true
  BENCH_MD=$(/usr/bin/python3 - "$WORK/bench.json" "$LOAD_BEFORE" <<'PY'
import json, sys
try:
    b = json.load(open(sys.argv[1]))
except Exception as e:
    print(f"(benchmark failed: {e})"); sys.exit()
rows = ["| case | median | unit | counters |", "|---|---:|---|---|"]
for x in b["benchmarks"]:
    if x.get("run_type") == "aggregate" and x.get("aggregate_name") == "median":
        extra = ", ".join(f"{k} {x[k]:.2f}" for k in ("pre_ms", "inference_ms", "post_ms", "input_px", "passes") if k in x)
        rows.append(f"| {x['run_name'].replace('/min_time:2.000', '').replace('/real_time', '')} | {x['real_time']:.2f} | {x['time_unit']} | {extra} |")
    elif x.get("error_occurred"):
        rows.append(f"| {x['name'].split('/')[0]} | skipped | | {x.get('error_message', '')} |")
ctx = b.get("context", {})
print("\n".join(rows))
print()
print(f"Median of 5 repetitions, wall time (Google Benchmark, {ctx.get('num_cpus', '?')} CPUs, OpenCV dnn CPU backend"
      f" with its default threads); load average before the run: {sys.argv[2]}. Detect = pre + inference + post;"
      " BM_Detect_Committed/2 = with 2x2 tiles (5 passes); DnnForward = bare setInput + forward (the baseline); Preprocess = ours vs LetterboxImage + blobFromImage.")
PY
)
  BENCH_CMD="${CMDS[-1]}"
fi

TARGETS=$(/usr/bin/python3 - "$WORK/test.json" "$WORK/bench.json" "$WORK/test_tiles${TILES}_fusion.json" "$TILES" \
  "$([ -f "$RESCORER" ] && echo "$WORK/test_tiles${TILES}_rescore.json")" <<'PY'
import json, os, sys
def handle_ap(j):
    return next((c["ap"] for c in j["classes"] if c["class"] == "handle"), None)
def ok(v, t, higher=True, digits=3):
    if v is None: return "not measured"
    good = v >= t if higher else v <= t
    return ("met" if good else f"missed by {abs(v - t):.{digits}f}")
try:
    t = json.load(open(sys.argv[1]))
except Exception:
    print("(no test split evaluated)"); sys.exit()
h = handle_ap(t)
ms = None
if os.path.exists(sys.argv[2]):
    try:
        for x in json.load(open(sys.argv[2]))["benchmarks"]:
            if x.get("run_name", "").startswith("BM_Detect_Committed/1/") and x.get("aggregate_name") == "median":
                ms = x["real_time"]
    except Exception:
        pass
print("| target (issue 4) | value | |\n|---|---:|---|")
print(f"| handle AP@0.5 on test >= 0.55 | {h if h is None else f'{h:.3f}'} | {ok(h, 0.55)} |")
m = t["map"]
print(f"| 4-class mAP@0.5 on test >= 0.45 (YOLOv3 baseline 45 %) | {m if m is None else f'{m:.3f}'} | {ok(m, 0.45)} |")
print(f"| median ms per image (Detect, input size of the model) <= 30 | {ms if ms is None else f'{ms:.1f}'} | {ok(ms, 30.0, False, 1)} |")
if int(sys.argv[4]) > 1 and os.path.exists(sys.argv[3]):
    tt = json.load(open(sys.argv[3])); n = sys.argv[4]
    ht = handle_ap(tt)
    print(f"| handle AP@0.5 on test >= 0.55, with {n}×{n} tiles + box fusion | {ht:.3f} | {ok(ht, 0.55)} |")
    print(f"| 4-class mAP@0.5 on test >= 0.45, with {n}×{n} tiles + box fusion | {tt['map']:.3f} | {ok(tt['map'], 0.45)} |")
    if sys.argv[5] and os.path.exists(sys.argv[5]):  # + the optional second-stage re-scorer (--rescorer)
        hr = handle_ap(json.load(open(sys.argv[5])))
        print(f"| handle AP@0.5 on test >= 0.55, with {n}×{n} tiles + box fusion + re-scorer | {hr:.3f} | {ok(hr, 0.55)} |")
PY
)

SIDE="${MODEL%.onnx}.json"
MODEL_INFO="\`$MODEL\` ($(du -h "$MODEL" | cut -f1), sha256 $(sha256sum "$MODEL" | cut -c1-12))"
[ -f "$SIDE" ] && MODEL_INFO+=", sidecar: $(/usr/bin/python3 -c "import json,sys;d=json.load(open(sys.argv[1]));print('input', d.get('input_size'), 'px, layout', d.get('layout'))" "$SIDE")"
{
  echo "## Detection (issue 4)"
  echo
  echo "Model: $MODEL_INFO; model card \`models/README.md\`."
  echo
  echo "Protocol (DESIGN §6): \`ajar detect\` (letterbox top-left, RGB/255, class-aware NMS IoU $NMS_IOU,"
  echo "score > $THRESH, at most $MAX_DET boxes per image, boxes clipped to the image). AP@0.5: VOC devkit"
  echo "matching (detections by decreasing score; the best-IoU label of the class is a true positive when"
  echo "IoU >= 0.5 and not yet matched), all-point interpolated area under the precision envelope; mAP = mean"
  echo "over the four classes. Recognition rate (Klingbeil et al., Table II): over images with a labelled"
  echo "handle, the top-scoring handle box has IoU > 0.5 with one. Detection rate (KMR iiwa §II-B): the"
  echo "highest-confidence handle box with score >= $OPERATING (ties: larger area) has IoU >= 0.5 with a"
  echo "labelled handle; false alarms count images without a labelled handle where a box is selected."
  echo "Labels are DoorDetect's as shipped (incomplete in places, not fixed)."
  echo
  echo "$TARGETS"
  echo "$SPLIT_MD"
  if [ -n "$TILE_MD" ]; then
    echo "### Tiled inference (\`ajar detect --tiles $TILES\`)"
    echo
    echo "Full image plus $TILES×$TILES overlapping tiles (overlap 0.15 of the image side), each letterboxed"
    echo "to the model's input and so magnified; only handle boxes are taken from the tiles. The handle"
    echo "candidates of all passes are merged either by class-aware NMS or, the default"
    echo "(\`--tile-merge fusion\`), by weighted boxes fusion (Solovyev et al. 2021, highest member score,"
    echo "IoU ≥ 0.45; chosen on val), which averages the full-pass and tile boxes of one handle; the other"
    echo "classes always go through NMS. Same model, same protocol; the time is the CLI's median over the"
    echo "split (all passes), taken while this evaluation ran. The re-scorer row (when \`$RESCORER\` exists)"
    echo "adds the second-stage handle classifier on a crop around each fused handle box"
    echo "(score = det^(1-α) · p^α, α and the crop from its sidecar; model card \`models/README.md\`); off by default."
    echo
    echo "$TILE_MD"
    echo
  fi
  echo "### Precision-recall"
  echo
  echo "$PLOTS"
  echo
  echo "Made by: \`$PLOT_CMD\`"
  echo
  echo "### Speed"
  echo
  echo "$BENCH_MD"
  echo
  [ -n "${BENCH_CMD:-}" ] && echo "Made by: \`$BENCH_CMD\`" && echo
  echo "### Commands"
  echo
  echo '```'
  printf '%s\n' "${CMDS[@]}"
  echo '```'
  echo
  echo "Machine: $MACHINE, shared with other jobs (training) while this ran."
  echo
} > "$SECTION"
echo "wrote $SECTION" >&2
