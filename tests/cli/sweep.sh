#!/usr/bin/env bash
# tools/sweep: a tiny sweep of 2 seeds, 2 runs at a time, then its results table; the runs equal
# direct runs of the example with the same flags, and a second sweep into the same folder is refused
# without touching the first one's files; an algorithms x seeds sweep names each run after its algorithm.
# Usage: sweep.sh EXAMPLE_BINARY
set -euo pipefail
bin="$1"
root="$(cd "$(dirname "$0")/../.." && pwd)"
py=python3
command -v python3 > /dev/null || py=/usr/bin/python3
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
tiny=(--iterations 2 --eval-every 1 --rl-updates 5 --vae-updates 1)
"$py" "$root/tools/sweep" --bin "$bin" --presets fast --seeds 1,2 --jobs 2 --out "$dir/sweep" -- "${tiny[@]}" > "$dir/sweep.log"
cat "$dir/sweep.log"
fails=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAIL: $1"; fails=$((fails + 1)); fi; }
check "both runs wrote their summary" '[ -s "$dir/sweep/fast_s1/summary.json" ] && [ -s "$dir/sweep/fast_s2/summary.json" ]'
check "the table has the group over seeds 1,2" 'grep -q "^| fast | 1,2 | 2 |" "$dir/sweep/results.md"'
check "the table has mean ± spread" 'grep "^| fast " "$dir/sweep/results.md" | grep -q "±"'
check "at most 2 runs at a time, 2 reached" 'grep -q "(at most 2 at a time), 0 failed" "$dir/sweep.log"'
"$bin" --preset fast --seed 2 --threads 1 "${tiny[@]}" --out "$dir/direct" > /dev/null
strip_wall() { cut -d, -f1,2,4- "$1"; }
check "a sweep run equals the direct run" 'diff <(strip_wall "$dir/sweep/fast_s2/eval.csv") <(strip_wall "$dir/direct/eval.csv") > /dev/null'
before=$(sha256sum "$dir/sweep/fast_s1/eval.csv")
if "$py" "$root/tools/sweep" --bin "$bin" --seeds 1 --jobs 1 --out "$dir/sweep" -- "${tiny[@]}" > "$dir/again.log" 2>&1; then
  echo "FAIL: a second sweep over existing runs succeeded"; fails=$((fails + 1))
else
  check "a second sweep is refused and reports the failure" 'grep -q "1 failed: fast_s1" "$dir/again.log" && grep -q "exists and is not empty" "$dir/sweep/fast_s1.log"'
fi
"$py" "$root/tools/sweep" --bin "$bin" --algorithms simbelief,varibad --seeds 3 --jobs 2 --out "$dir/both" -- "${tiny[@]}" > "$dir/both.log"
check "an algorithms x seeds sweep: one run per algorithm, named after it" '[ -s "$dir/both/fast_s3/summary.json" ] && [ -s "$dir/both/varibad_fast_s3/summary.json" ]'
check "each run trained its algorithm" 'grep -q "\"algorithm\": \"varibad\"" "$dir/both/varibad_fast_s3/summary.json" && grep -q "\"algorithm\": \"simbelief\"" "$dir/both/fast_s3/summary.json"'
check "the table has a row per algorithm" 'grep -q "^| fast | 3 |" "$dir/both/results.md" && grep -q "^| varibad_fast | 3 |" "$dir/both/results.md"'
check "the first sweep's files are untouched" '[ "$before" = "$(sha256sum "$dir/sweep/fast_s1/eval.csv")" ]'
echo "$fails failed"
[ "$fails" -eq 0 ]
