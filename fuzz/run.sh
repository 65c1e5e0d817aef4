#!/usr/bin/env bash
# Runs every libFuzzer harness for a bounded time (issue 36; `make fuzz` calls it).
#   fuzz/run.sh BUILD_DIR [SECONDS_EACH] [HARNESS...]
# Seeds: fuzz/make_seeds.py into BUILD_DIR/seeds; each harness's working corpus (kept between runs,
# so coverage accumulates) is BUILD_DIR/corpus/<name>. A crash, leak, sanitizer report or a broken
# reader contract leaves its input in BUILD_DIR/crashes/ and makes the script fail. Executions per
# run are appended to BUILD_DIR/fuzz_runs.tsv; the totals per harness are printed at the end.
# Runs $(nproc) harnesses at a time (FUZZ_JOBS to change).
set -uo pipefail
build=${1:?usage: fuzz/run.sh BUILD_DIR [SECONDS_EACH] [HARNESS...]}
secs=${2:-60}
shift $(( $# >= 2 ? 2 : 1 ))
here=$(cd "$(dirname "$0")" && pwd)
build=$(cd "$build" && pwd)
jobs=${FUZZ_JOBS:-$(nproc)}
names=("$@")
if [ ${#names[@]} -eq 0 ]; then
  for b in "$build"/fuzz/ajar_fuzz_*; do names+=("${b##*/ajar_fuzz_}"); done
fi
rm -rf "$build/seeds" && /usr/bin/python3 "$here/make_seeds.py" "$build/seeds" || exit 1
mkdir -p "$build/crashes" "$build/logs"
[ -f "$build/fuzz_runs.tsv" ] || printf 'date\tharness\tseconds\texecutions\tcoverage\tresult\n' > "$build/fuzz_runs.tsv"

run_one() {
  local n=$1 bin="$build/fuzz/ajar_fuzz_$1" log="$build/logs/$1.log"
  mkdir -p "$build/corpus/$n"
  cp -n "$build/seeds/$n"/* "$build/corpus/$n/" 2>/dev/null
  # Leaks count (detect_leaks); 2 GB RSS and 4 s per input bound the bombs; -timeout catches hangs.
  ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$bin" "$build/corpus/$n" -max_total_time="$secs" -timeout=4 -rss_limit_mb=2048 -malloc_limit_mb=2048 \
      -artifact_prefix="$build/crashes/$n-" -print_final_stats=1 -close_fd_mask=1 > "$log" 2>&1
  local rc=$?
  local execs cov
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  local result=ok
  [ $rc -eq 0 ] || result="FAILED(rc=$rc)"
  printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$(date -u +%FT%TZ)" "$n" "$secs" "${execs:-0}" "${cov:-0}" "$result" >> "$build/fuzz_runs.tsv"
  printf 'fuzz: %-18s %9s executions  cov %5s  %s\n' "$n" "${execs:-0}" "${cov:-0}" "$result"
  [ $rc -eq 0 ] || { echo "fuzz: $n: see $log"; tail -30 "$log"; }
  return $rc
}

echo "fuzz: ${#names[@]} harnesses, ${secs} s each, ${jobs} at a time"
fail=0
pids=()
for n in "${names[@]}"; do
  [ -x "$build/fuzz/ajar_fuzz_$n" ] || { echo "fuzz: no harness $n" >&2; fail=1; continue; }
  run_one "$n" &
  pids+=($!)
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || fail=1; done
done
for p in $(jobs -rp); do wait "$p" || fail=1; done
echo "fuzz: executions per harness, all runs in $build/fuzz_runs.tsv:"
awk -F'\t' 'NR > 1 { n[$2] += $4; if ($6 != "ok") bad[$2]++ } END { for (h in n) printf "  %-18s %12d%s\n", h, n[h], (h in bad ? "  (" bad[h] " failed runs)" : "") }' \
  "$build/fuzz_runs.tsv" | sort
ls "$build/crashes" | grep -q . && { echo "fuzz: inputs that failed are in $build/crashes/"; fail=1; }
exit $fail
