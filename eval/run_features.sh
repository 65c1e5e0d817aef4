#!/usr/bin/env bash
# Features evaluation (issue 5): renders synthetic evaluation frames (seeds never used to fit the
# keypoint model), runs `ajar features` with truth boxes and detector boxes, depth and laser,
# compares with truth.jsonl, times the stages after detection, and runs the context ablation on
# DoorDetect test. Writes eval/sections/20_features.md and eval/figures/features_*.png.
#   eval/run_features.sh [BUILD]     (env: FEATURES_EVAL_FRAMES=300 FEATURES_EVAL_SEED=5001)
set -euo pipefail
BUILD=${1:-build}
cd "$(dirname "$0")/.."
AJAR="$BUILD/cli/ajar"
WORK=${FEATURES_EVAL_WORK:-out/eval/features}
FRAMES=${FEATURES_EVAL_FRAMES:-300}
SEED=${FEATURES_EVAL_SEED:-5001}
SECTION=eval/sections/20_features.md
FIG=eval/figures
mkdir -p "$WORK" eval/sections "$FIG"
CMDS=()
run() { CMDS+=("$*"); echo "+ $*" >&2; "$@"; }

DATA="$WORK/synth_seed$SEED"
if [ ! -f "$DATA/truth.jsonl" ] || [ "$(wc -l < "$DATA/truth.jsonl")" -ne "$FRAMES" ]; then
  run "$AJAR" synth --out "$DATA" --frames "$FRAMES" --seed "$SEED" --sensors depth,laser --kind mixed -q
else
  CMDS+=("$AJAR synth --out $DATA --frames $FRAMES --seed $SEED --sensors depth,laser --kind mixed -q  (cached)")
fi

RUNS=()
T0=$(date +%s.%N)
for sensor in depth laser; do
  run "$AJAR" features "$DATA/frames" --rig "$DATA/rig.yaml" --boxes "truth=$DATA/truth.jsonl" --sensor "$sensor" \
    --out "$WORK/${sensor}_truth.jsonl" -q || true
  RUNS+=(--run "${sensor}, truth boxes=$WORK/${sensor}_truth.jsonl")
done
# Ablations (truth boxes): box keypoints (view-dependent α β γ) instead of the handle's own depth
# pixels; the paper's constant α β γ on top of that (Klingbeil / KMR iiwa as published, with this
# project's plane checks); the KMR iiwa mask alone; Klingbeil's Eq. 1 on the raw scan points.
run "$AJAR" features "$DATA/frames" --rig "$DATA/rig.yaml" --boxes "truth=$DATA/truth.jsonl" --sensor depth \
  --box-keypoints --out "$WORK/depth_truth_boxkp.jsonl" -q || true
RUNS+=(--run "depth, truth boxes, box keypoints α β γ=$WORK/depth_truth_boxkp.jsonl")
run "$AJAR" features "$DATA/frames" --rig "$DATA/rig.yaml" --boxes "truth=$DATA/truth.jsonl" --sensor depth \
  --box-keypoints --constant-keypoints --out "$WORK/depth_truth_constkp.jsonl" -q || true
RUNS+=(--run "depth, truth boxes, constant α β γ=$WORK/depth_truth_constkp.jsonl")
run "$AJAR" features "$DATA/frames" --rig "$DATA/rig.yaml" --boxes "truth=$DATA/truth.jsonl" --sensor depth \
  --kmr-mask-only --out "$WORK/depth_truth_kmrmask.jsonl" -q || true
RUNS+=(--run "depth, truth boxes, KMR mask only=$WORK/depth_truth_kmrmask.jsonl")
run "$AJAR" features "$DATA/frames" --rig "$DATA/rig.yaml" --boxes "truth=$DATA/truth.jsonl" --sensor laser \
  --box-keypoints --out "$WORK/laser_truth_boxkp.jsonl" -q || true
RUNS+=(--run "laser, truth boxes, box keypoints α β γ=$WORK/laser_truth_boxkp.jsonl")
run "$AJAR" features "$DATA/frames" --rig "$DATA/rig.yaml" --boxes "truth=$DATA/truth.jsonl" --sensor laser \
  --laser-raw-psi --out "$WORK/laser_truth_rawpsi.jsonl" -q || true
RUNS+=(--run "laser, truth boxes, raw Ψ (Klingbeil Eq. 1)=$WORK/laser_truth_rawpsi.jsonl")
HAVE_MODEL=0
if [ -f models/handle_detector.onnx ]; then
  HAVE_MODEL=1
  for sensor in depth laser; do
    run "$AJAR" features "$DATA/frames" --rig "$DATA/rig.yaml" --boxes detect --sensor "$sensor" \
      --out "$WORK/${sensor}_detect.jsonl" -q || true
    RUNS+=(--run "${sensor}, detector boxes=$WORK/${sensor}_detect.jsonl")
    # detector with 2x2 magnified tiles for handles (ajar detect --tiles 2; on dev seed 101, depth:
    # detection recall 44 -> 62 %, within 2 cm over all targets 36.1 -> 49.0 %)
    run "$AJAR" features "$DATA/frames" --rig "$DATA/rig.yaml" --boxes detect --sensor "$sensor" \
      --detector-tiles 2 --out "$WORK/${sensor}_detect_tiles2.jsonl" -q || true
    RUNS+=(--run "${sensor}, detector boxes, 2x2 tiles=$WORK/${sensor}_detect_tiles2.jsonl")
    # Klingbeil's full context (prior + k-means + two-handle band) instead of the default prior alone
    run "$AJAR" features "$DATA/frames" --rig "$DATA/rig.yaml" --boxes detect --sensor "$sensor" \
      --context prior,kmeans,band --out "$WORK/${sensor}_detect_fullctx.jsonl" -q || true
    RUNS+=(--run "${sensor}, detector boxes, prior + k-means + band=$WORK/${sensor}_detect_fullctx.jsonl")
  done
fi

run /usr/bin/python3 eval/features_eval.py --truth "$DATA/truth.jsonl" --rig "$DATA/rig.yaml" "${RUNS[@]}" --out-md "$WORK/tables.md" \
  --fig-dir "$FIG" --fig-rel figures --json "$WORK/summary.json" > /dev/null
run /usr/bin/python3 eval/features_eval.py --truth "$DATA/truth.jsonl" --rig "$DATA/rig.yaml" "${RUNS[@]}" --all-handles \
  --out-md "$WORK/tables_all.md" --fig-dir "$WORK/fig_all" > /dev/null

BENCH_MD="(benchmark not built)"
if [ -x "$BUILD/bench/ajar_bench" ]; then
  run "$BUILD/bench/ajar_bench" --benchmark_filter='BM_(Features|Context)' --benchmark_repetitions=5 \
    --benchmark_report_aggregates_only=true --benchmark_format=json --benchmark_out="$WORK/bench.json" > /dev/null
  BENCH_MD=$(/usr/bin/python3 - "$WORK/bench.json" <<'PY'
import json, sys
b = json.load(open(sys.argv[1]))
rows = ["| case | median (ms) | mean (ms) |", "|---|---|---|"]
agg = {}
for x in b["benchmarks"]:
    if x.get("run_type") == "aggregate":
        agg.setdefault(x["run_name"], {})[x["aggregate_name"]] = x["real_time"]
for k, v in agg.items():
    rows.append(f"| {k} | {v.get('median', float('nan')):.3f} | {v.get('mean', float('nan')):.3f} |")
print("\n".join(rows))
PY
)
fi

ABLATION_MD="Not measured: the detector model models/handle_detector.onnx is absent."
TEST_DIR=../shared/datasets/doordetect/test
if [ "$HAVE_MODEL" = 1 ] && [ -d "$TEST_DIR/images" ]; then
  run "$AJAR" prior ablate "$TEST_DIR/images" --prior models/handle_prior.json --out "$WORK/ablation.jsonl" -q || true
  run /usr/bin/python3 eval/context_ablation.py "$WORK/ablation.jsonl" --split test --out-md "$WORK/ablation.md" > /dev/null \
    && ABLATION_MD=$(cat "$WORK/ablation.md") || ABLATION_MD="Ablation failed (see the commands below)."
fi

MACHINE="$(uname -srm); $(nproc) CPU cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')), shared with other jobs"
{
  echo "## Key features and task frames (issue 5)"
  echo
  echo "$FRAMES synthetic frames (\`ajar synth --kind mixed --seed $SEED\`, depth + laser), never used to fit"
  echo "α, β, γ (models/keypoints.json: $(/usr/bin/python3 -c 'import json;print(json.load(open("models/keypoints.json")).get("fitted_from",""))' 2>/dev/null || echo '?'))."
  echo "One target handle per frame with a visible box; lost or unmatched handles count as misses in"
  echo "\"within 2 cm\". Axis errors are in the truth handle frame (KMR iiwa: x along the door, y up, z"
  echo "out of the door; their Table I: 8.6 / 12.1 / 6.5 mm). Klingbeil et al.: 93.2 % within 2 cm."
  echo "NEES: position part of the reported covariance (3 dof: mean 3 and 95 % inside when consistent)."
  echo
  echo "Depth (default): the door plane from the KMR iiwa mask (fallback masks below / beside; planes tilted out of the"
  echo "vertical or not around the handle rejected), refined on the front around the handle; p1 / p2 measured on the"
  echo "handle's own depth pixels standing out of that plane (standoff, thickness, Klingbeil Table I points; box keypoints"
  echo "α β γ as the fallback). Laser: door line on the scan points inside the front's box, Eq. 1 t* on the fitted line;"
  echo "p1_img / p2_img measured on the handle's silhouette in the colour image against the door colour (followed up to"
  echo "3 px past the box where it crosses the box's edge; bars: midpoint of the ends on the laser's door plane; levers"
  echo "seen within 42° of the normal: rosette centre moved out by the standoff, at the arm's height; knobs seen more"
  echo "than 27° off the normal: silhouette centre + half the parallax), view-dependent box keypoints α β γ elsewhere and"
  echo "where the handle does not stand out by colour (view limits chosen on fitting seeds 101–102);"
  echo "fronts that do not reach the scan plane and handles cut by the image border get a status and reason, not a frame;"
  echo "a cabinet or drawer front whose bottom edge the image border cuts (its crossing of the scan plane unchecked) keeps"
  echo "its laser frame with σ 0.085 m of plane offset along the viewing ray in the covariance and scan_plane_unverified"
  echo "(LaserFusionOptions::unverified_front_sigma_m, the RMS over development seeds 201–202)."
  echo "Handle kind (when not given): the box's metric width on the door plane against the width a knob shows in that view"
  echo "(knob-width line, fitted on dev seeds 101–102, 201–202); door handles seen from the lever's free-end side, no wider"
  echo "than a knob there: the silhouette's lower end (a lever's arm is thin, a knob's two ends are tall)."
  echo "The targets are checked against \"all targets\" (every miss counts); the other columns say where the misses are."
  echo "Laser: a horizontal 2D scan can only measure fronts that cross its plane, so the laser rows state two denominators,"
  echo "all targets and the fronts crossing the scan plane (table \"Laser runs by population\"); both are reported, the"
  echo "first is the issue's target as written."
  echo "Detector boxes: \`ajar features --boxes detect\` with the default context, the score prior alone"
  echo "(\`--context prior\`: the height prior, as the rig gives the camera height); the rows \"prior + k-means + band\""
  echo "run Klingbeil's full context (\`--context prior,kmeans,band\`, the default before the eighth session), which"
  echo "widens thin bar boxes (k-means) and keeps at most two handles at one height (band)."
  echo
  cat "$WORK/tables.md"
  echo "All visible handles (not only the target):"
  echo
  sed -n '1,/^$/p' "$WORK/tables_all.md"
  echo "Targets (issue 5): depth + truth boxes MAE ≤ 4 mm per axis, ≥ 99 % within 2 cm, v1 ≤ 1°; laser + truth"
  echo "boxes ≥ 95 % within 2 cm; detector boxes ≥ 93.2 % within 2 cm."
  [ "$HAVE_MODEL" = 1 ] || echo "Detector boxes: not measured (models/handle_detector.onnx absent when this ran)."
  echo
  echo "### Time after detection (one 640×480 frame, one handle)"
  echo
  echo "$BENCH_MD"
  echo
  echo "### Context ablation on DoorDetect test (Klingbeil §III-A)"
  echo
  echo "$ABLATION_MD"
  echo
  echo "### Commands"
  echo
  echo '```'
  for c in "${CMDS[@]}"; do echo "$c"; done
  echo '```'
  echo
  echo "Machine: $MACHINE. Date: $(date -u +%Y-%m-%dT%H:%MZ)."
} > "$SECTION"
echo "wrote $SECTION" >&2
