#!/usr/bin/env bash
# Stereo evaluation (issue 6): builds the C++17 target ajar_eval_stereo (eval/stereo_eval.cpp; ViSP
# 3.5 headers need C++17) in BUILD, runs the tracker (vs CSRT, KCF, vpDot2), door-axis (vs noise)
# and fusion evaluation on synthetic stereo sequences (seeds 9104, 9106, 9110: lever handles, never
# used in development; development used 101, 1, 7), writes eval/sections/30_stereo.md and
# eval/figures/stereo_*.png.
# Main rows render the colour images with pixel-area integration (3×3 rays per pixel, adaptive on
# edges: RenderOptions::supersample); one row set with 1 ray per pixel shows the effect.
#   eval/run_stereo.sh [BUILD]   (env: STEREO_EVAL_FRAMES=120 STEREO_EVAL_SEEDS=9104,9106,9110
#                                 STEREO_EVAL_SUPERSAMPLE=3 STEREO_EVAL_COMPARE_SUPERSAMPLE=1)
set -euo pipefail
BUILD=${1:-build}
cd "$(dirname "$0")/.."
FRAMES=${STEREO_EVAL_FRAMES:-120}
SEEDS=${STEREO_EVAL_SEEDS:-9104,9106,9110}
WORK=${STEREO_EVAL_WORK:-out/eval/stereo}
SS=${STEREO_EVAL_SUPERSAMPLE:-3}
SS_CMP=${STEREO_EVAL_COMPARE_SUPERSAMPLE:-1}
mkdir -p "$WORK" eval/sections eval/figures
# The build's C++17 target ajar_eval_stereo (eval/CMakeLists.txt, built when ViSP is found).
BIN="$BUILD/eval/ajar_eval_stereo"
COMPILE="cmake --build $BUILD --target ajar_eval_stereo -j2"
echo "+ $COMPILE" >&2
$COMPILE
[ -x "$BIN" ] || { echo "run_stereo.sh: $BIN was not built (ViSP not found? install libvisp-dev, reconfigure)" >&2; exit 1; }
RUN="$BIN $WORK --frames $FRAMES --seeds $SEEDS --axis-frames 8 --supersample $SS --compare-supersample $SS_CMP"
echo "+ $RUN" >&2
T0=$(date +%s)
$RUN > "$WORK/stereo_eval.stdout"
T1=$(date +%s)
# Close placement: the sequence generator keeps the camera >= 1.2 m from the handle by default, so
# the main rows have no frame <= 1.2 m (the M_p target's range); the same seeds with the camera
# allowed from 0.8 m (SequenceOptions::min_camera_distance_m), tracker and fusion only.
NEAR_MIN=${STEREO_EVAL_NEAR_MIN_DISTANCE:-0.8}
RUN_NEAR="$BIN $WORK/near --frames $FRAMES --seeds $SEEDS --supersample $SS --compare-supersample 0 --skip-axis 1 --seq-min-distance $NEAR_MIN"
echo "+ $RUN_NEAR" >&2
$RUN_NEAR > "$WORK/near.stdout"
cp "$WORK/tracking_error.png" eval/figures/stereo_tracking_error.png
cp "$WORK/fusion_error.png" eval/figures/stereo_fusion_error.png
cp "$WORK/fusion_orientation.png" eval/figures/stereo_fusion_orientation.png
BENCH=""
if [ -x "$BUILD/bench/ajar_bench" ]; then
  BENCH=$("$BUILD/bench/ajar_bench" --benchmark_filter='BM_Stereo|BM_Csrt|BM_Kcf' --benchmark_repetitions=5 \
    --benchmark_report_aggregates_only=true 2>/dev/null | grep -E "median" || true)
fi
{
  echo "## Stereo: power-image tracker, line-plane door axis, task-frame fusion (issue 6)"
  echo
  cat "$WORK/stereo_eval.md"
  echo "### Close placement: camera from $NEAR_MIN m (the M_p target's ≤ 1.2 m range)"
  echo
  echo "The same seeds and renderer with \`SequenceOptions::min_camera_distance_m = $NEAR_MIN\` (default 1.2; a"
  echo "seed whose close placements all collide with the leaf's sweep falls back to the usual range). Tracker"
  echo "rows and the M_p diagnosis only (the camera-distance note in the text above describes the main rows):"
  echo
  awk '/^\| seed \| rays\/pixel \| frames/{p=1} p{print} /^Targets:/{exit}' "$WORK/near/stereo_eval.md"
  echo
  if [ -n "$BENCH" ]; then
    echo "### Benchmark (Google Benchmark medians of 5 repetitions, same process)"
    echo
    echo '```'
    echo "$BENCH"
    echo '```'
    echo
  fi
  echo "### Reproduce"
  echo
  echo '```'
  echo "$COMPILE"
  echo "$RUN"
  echo "$RUN_NEAR"
  echo "$BUILD/bench/ajar_bench --benchmark_filter='BM_Stereo|BM_Csrt|BM_Kcf' --benchmark_repetitions=5 --benchmark_report_aggregates_only=true"
  echo '```'
  echo
  echo "Machine: $(nproc) CPU cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), shared with other jobs; run time $((T1 - T0)) s; $(date -u +%Y-%m-%dT%H:%MZ)."
} > eval/sections/30_stereo.md
echo "wrote eval/sections/30_stereo.md" >&2
