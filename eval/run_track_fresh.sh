#!/usr/bin/env bash
# The tracker and the door axis on 40 fresh sequences (issue 33, point 1): eval/track_eval.py on its
# REPORT_SEEDS (never used for a choice; choices are made with `eval/track_eval.py --set dev`), with
# default options of `ajar synth --sequence`, `ajar track` and `ajar axis`. Writes
# eval/sections/31_track_fresh.md. About 16 minutes on 2 cores (TRACK_FRESH_JOBS=2). Every seed is
# rendered and run again (TRACK_FRESH_REUSE=1 keeps the seeds a previous run finished: only for the
# same build).
#   eval/run_track_fresh.sh [BUILD]
set -euo pipefail
BUILD=${1:-build}
cd "$(dirname "$0")/.."
SECTION=eval/sections/31_track_fresh.md
mkdir -p eval/sections
TMP=$(mktemp)
/usr/bin/python3 eval/track_eval.py --ajar "$BUILD/cli/ajar" --set report --jobs "${TRACK_FRESH_JOBS:-2}" \
  --work out/eval/track_fresh/report --md "$TMP" $([ "${TRACK_FRESH_REUSE:-0}" = 1 ] || echo --force)
{
  echo "## Tracker and door axis on fresh sequences (issue 33)"
  echo
  cat "$TMP"
} > "$SECTION"
rm -f "$TMP"
echo "wrote $SECTION" >&2
