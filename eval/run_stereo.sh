#!/usr/bin/env bash
# Stereo evaluation (issue 6): builds eval/stereo_eval.cpp against the build's libajar, runs the
# tracker (vs CSRT, KCF, vpDot2), door-axis (vs noise) and fusion evaluation on synthetic stereo
# sequences (ViSP 3.5 headers need C++17) (seeds 9104, 9106, 9110: lever handles, never used in development), writes eval/sections/30_stereo.md and
# eval/figures/stereo_*.png.
#   eval/run_stereo.sh [BUILD]   (env: STEREO_EVAL_FRAMES=120 STEREO_EVAL_SEEDS=9104,9106,9110)
set -euo pipefail
BUILD=${1:-build}
cd "$(dirname "$0")/.."
FRAMES=${STEREO_EVAL_FRAMES:-120}
SEEDS=${STEREO_EVAL_SEEDS:-9104,9106,9110}
WORK=${STEREO_EVAL_WORK:-out/eval/stereo}
mkdir -p "$WORK" eval/sections eval/figures
BIN="$WORK/stereo_eval"
CXX=${CXX:-g++}
CCACHE=$(command -v ccache || true)
COMPILE="$CCACHE $CXX -std=c++17 -O2 -w -DNDEBUG eval/stereo_eval.cpp -o $BIN -Ilib/include -I/usr/include/eigen3 \
  -I/usr/include/opencv4 -I/usr/include/x86_64-linux-gnu -L$BUILD/lib -Wl,-rpath,$(realpath "$BUILD/lib") -lajar \
  -lopencv_tracking -lopencv_video -lopencv_imgcodecs -lopencv_imgproc -lopencv_core -lvisp_blob -lvisp_core"
echo "+ $COMPILE" >&2
$COMPILE
RUN="$BIN $WORK --frames $FRAMES --seeds $SEEDS --axis-frames 8"
echo "+ $RUN" >&2
T0=$(date +%s)
$RUN > "$WORK/stereo_eval.stdout"
T1=$(date +%s)
cp "$WORK/tracking_error.png" eval/figures/stereo_tracking_error.png
cp "$WORK/fusion_error.png" eval/figures/stereo_fusion_error.png
BENCH=""
if [ -x "$BUILD/bench/ajar_bench" ]; then
  BENCH=$("$BUILD/bench/ajar_bench" --benchmark_filter='BM_Stereo|BM_Csrt|BM_Kcf' --benchmark_repetitions=5 \
    --benchmark_report_aggregates_only=true 2>/dev/null | grep -E "median" || true)
fi
{
  echo "## Stereo: power-image tracker, line-plane door axis, task-frame fusion (issue 6)"
  echo
  cat "$WORK/stereo_eval.md"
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
  echo "$BUILD/bench/ajar_bench --benchmark_filter='BM_Stereo|BM_Csrt|BM_Kcf' --benchmark_repetitions=5 --benchmark_report_aggregates_only=true"
  echo '```'
  echo
  echo "Machine: $(nproc) CPU cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), shared with other jobs; run time $((T1 - T0)) s; $(date -u +%Y-%m-%dT%H:%MZ)."
} > eval/sections/30_stereo.md
echo "wrote eval/sections/30_stereo.md" >&2
