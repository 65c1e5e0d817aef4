#!/usr/bin/env bash
# The main job on the bundled sample data; results and pictures under out/demo/.
# Each pipeline stage adds its step here as it lands.
set -euo pipefail
BUILD=${1:-build}
cd "$(dirname "$0")/.."
AJAR="$BUILD/cli/ajar"
OUT=out/demo
rm -rf "$OUT"
mkdir -p "$OUT"
SAMPLES=datasets/samples

echo "== rig"
if [ -f "$SAMPLES/mixed/rig.yaml" ]; then RIG="$SAMPLES/mixed/rig.yaml"; else RIG=datasets/examples/stereo_rig.yaml; fi
"$AJAR" calib show "$RIG" | tee "$OUT/rig.txt"

if [ -d "$SAMPLES" ]; then
  echo "== inputs (every image with its companions)"
  "$AJAR" inputs "$SAMPLES" --recursive --out "$OUT/inputs.jsonl"
fi

if [ -d "$SAMPLES" ]; then
  if [ -f models/handle_detector.onnx ] || [ -f "${AJAR_MODEL_DIR:-/nonexistent}/handle_detector.onnx" ]; then
    echo "== detect (DNN doors and handles -> $OUT/detections.jsonl; pictures in $OUT/detect)"
    "$AJAR" detect "$SAMPLES" --recursive --out "$OUT/detections.jsonl" --draw "$OUT/detect" \
      || echo "detect: some inputs failed (see above)"
  else
    echo "== detect: skipped, models/handle_detector.onnx is absent (make model trains it)"
  fi
fi

if [ -d "$SAMPLES/mixed/frames" ] && [ -f "$SAMPLES/mixed/truth.jsonl" ]; then
  echo "== features (handle boxes -> p1, p2, v1, turn, task frames; pictures in $OUT/features)"
  if [ -f models/handle_detector.onnx ]; then BOXES=detect; else BOXES="truth=$SAMPLES/mixed/truth.jsonl"; fi
  "$AJAR" features "$SAMPLES/mixed/frames" --rig "$SAMPLES/mixed/rig.yaml" --boxes "$BOXES" \
    --out "$OUT/features.jsonl" --draw "$OUT/features" || echo "features: some inputs failed (see above)"
fi

if [ -d "$SAMPLES/sequence/frames" ]; then
  SEQ=$SAMPLES/sequence
  echo "== track (power-image handle tracker on the stereo sequence, fused with the simulated hand trajectory hand.csv; pictures in $OUT/track)"
  "$AJAR" track "$SEQ/frames" --rig "$SEQ/rig.yaml" --hand "$SEQ/hand.csv" --out "$OUT/track.jsonl" --draw "$OUT/track" || echo "track: some inputs failed (see above)"
  echo "== axis (stereo line-plane door axis, N_p, task frame per pair; pictures in $OUT/axis)"
  "$AJAR" axis "$SEQ/frames" --rig "$SEQ/rig.yaml" --out "$OUT/axis.jsonl" --draw "$OUT/axis" || echo "axis: some inputs failed (see above)"
fi

echo
echo "demo results in $OUT/:"
ls -1 "$OUT"
