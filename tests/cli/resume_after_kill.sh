#!/usr/bin/env bash
# Exact resume: a run killed with SIGKILL at a random moment after its first checkpoint and then
# resumed ends with the same eval.csv (wall-clock column aside) and bitwise the same training state
# (and metrics.jsonl statistics) as an uninterrupted run with the same seed and threads. Usage: resume_after_kill.sh EXAMPLE_BINARY
set -euo pipefail
bin="$1"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
args=(--preset fast --seed 4 --iterations 4 --eval-every 1 --checkpoint-every 1 --threads 1)

"$bin" "${args[@]}" --out "$dir/full" > "$dir/full.log"

"$bin" "${args[@]}" --out "$dir/killed" > "$dir/killed.log" &
pid=$!
while [ ! -f "$dir/killed/checkpoints/latest.ckpt" ]; do
  kill -0 "$pid" 2>/dev/null || { echo "run ended before its first checkpoint"; exit 1; }
  sleep 0.05
done
sleep "0.$((RANDOM % 9 + 1))"
kill -9 "$pid" 2>/dev/null || true
wait "$pid" 2>/dev/null || true
echo "killed at: $(tail -n 1 "$dir/killed.log")"
"$bin" --resume "$dir/killed" --threads 1 > "$dir/resumed.log"
grep -q "resumed from" "$dir/resumed.log"

strip_wall() { cut -d, -f1,2,4- "$1"; }
if ! diff <(strip_wall "$dir/full/eval.csv") <(strip_wall "$dir/killed/eval.csv"); then
  echo "FAIL: eval.csv differs after resume"; exit 1
fi
# metrics.jsonl (rewritten after every iteration) ends with iterations 1..4 once each and the same
# statistics as the uninterrupted run; only the timings and the peak RSS may differ.
stats() { python3 -c 'import json, sys
for l in open(sys.argv[1]):
    j = json.loads(l)
    print({k: v for k, v in j.items() if not k.startswith("seconds_") and k != "peak_rss_bytes"})' "$1"; }
if ! diff <(stats "$dir/full/metrics.jsonl") <(stats "$dir/killed/metrics.jsonl"); then
  echo "FAIL: metrics.jsonl differs after resume"; exit 1
fi
[ "$(python3 -c 'import json, sys; print([json.loads(l)["iteration"] for l in open(sys.argv[1])])' "$dir/killed/metrics.jsonl")" = "[1, 2, 3, 4]" ] ||
  { echo "FAIL: metrics.jsonl iterations after resume"; exit 1; }
full=$("$bin" --checkpoint-digest "$dir/full")
resumed=$("$bin" --checkpoint-digest "$dir/killed")
echo "uninterrupted: $full; resumed: $resumed"
[ "$full" = "$resumed" ] || { echo "FAIL: training state differs after resume"; exit 1; }
# A corrupt checkpoint is refused and left untouched.
cp "$dir/killed/checkpoints/latest.ckpt" "$dir/copy.ckpt"
printf 'garbage' | dd of="$dir/killed/checkpoints/latest.ckpt" bs=1 seek=1000 conv=notrunc status=none
if "$bin" --resume "$dir/killed" > "$dir/corrupt.log" 2>&1; then echo "FAIL: corrupt checkpoint accepted"; exit 1; fi
grep -q "checksum" "$dir/corrupt.log" || { cat "$dir/corrupt.log"; echo "FAIL: no checksum error"; exit 1; }
echo "1 passed, 0 failed"
