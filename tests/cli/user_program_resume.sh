#!/usr/bin/env bash
# The README's user program (examples/user_program.cpp, a simbelief::MetaRun): it writes a run
# folder with the example's files, and a run killed with SIGKILL after a checkpoint and resumed
# ends with the same eval.csv (wall clock aside), metrics and training state as an uninterrupted
# one. Also: the program in README.md is this file, line for line.
# Usage: user_program_resume.sh USER_PROGRAM POINT_ROBOT_SPARSE SOURCE_DIR
set -euo pipefail
bin="$1" example="$2" src="$3"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
iterations=5

readme_copy=$(awk '/^```cpp user_program/{on=1; next} on && /^```/{exit} on' "$src/README.md")
[ -n "$readme_copy" ] || { echo "FAIL: README.md has no \`\`\`cpp user_program block"; exit 1; }
diff <(printf '%s\n' "$readme_copy") <(sed -n '/^#include/,$p' "$src/examples/user_program.cpp") ||
  { echo "FAIL: README.md's user program is not examples/user_program.cpp (from its first #include)"; exit 1; }

"$bin" "$dir/full" "$iterations" > "$dir/full.log"
for f in config.json eval.csv metrics.jsonl summary.json checkpoints/latest.ckpt; do
  [ -s "$dir/full/$f" ] || { echo "FAIL: the run wrote no $f"; exit 1; }
done
head -n 1 "$dir/full/eval.csv" | grep -q '^iteration,env_steps,wall_seconds,split,success,return_mean,return_ep1' ||
  { echo "FAIL: eval.csv header"; exit 1; }
grep -q ',ood_1.5,' "$dir/full/eval.csv" || { echo "FAIL: no OOD rows in eval.csv"; exit 1; }
python3 -c 'import json, sys; s = json.load(open(sys.argv[1])); assert s["iterations"] == int(sys.argv[2]) and "1.5" in s["ood"], s' \
  "$dir/full/summary.json" "$iterations"

"$bin" "$dir/killed" "$iterations" > "$dir/killed.log" &
pid=$!
while [ ! -f "$dir/killed/checkpoints/latest.ckpt" ]; do
  kill -0 "$pid" 2>/dev/null || { echo "FAIL: run ended before its first checkpoint"; exit 1; }
  sleep 0.05
done
sleep "0.$((RANDOM % 9 + 1))"
kill -9 "$pid" 2>/dev/null || true
wait "$pid" 2>/dev/null || true
lines=$(wc -l < "$dir/killed/metrics.jsonl")
echo "killed after $lines iterations"
[ "$lines" -lt "$iterations" ] || { echo "FAIL: the run finished before it was killed"; exit 1; }
"$bin" "$dir/killed" "$iterations" --resume > "$dir/resumed.log"
grep -q "resumed from" "$dir/resumed.log" || { cat "$dir/resumed.log"; echo "FAIL: no resume"; exit 1; }

strip_wall() { cut -d, -f1,2,4- "$1"; }
diff <(strip_wall "$dir/full/eval.csv") <(strip_wall "$dir/killed/eval.csv") || { echo "FAIL: eval.csv differs"; exit 1; }
stats() { python3 -c 'import json, sys
for l in open(sys.argv[1]):
    j = json.loads(l)
    print({k: v for k, v in j.items() if not k.startswith("seconds_") and k != "peak_rss_bytes"})' "$1"; }
diff <(stats "$dir/full/metrics.jsonl") <(stats "$dir/killed/metrics.jsonl") || { echo "FAIL: metrics.jsonl differs"; exit 1; }
full=$("$example" --checkpoint-digest "$dir/full")
resumed=$("$example" --checkpoint-digest "$dir/killed")
echo "uninterrupted: $full; resumed: $resumed"
[ "$full" = "$resumed" ] || { echo "FAIL: training state differs after resume"; exit 1; }

# A checkpoint of another run is refused: its config document differs from this program's.
mkdir -p "$dir/other/checkpoints"
"$example" --preset fast --seed 2 --iterations 1 --checkpoint-every 1 --threads 1 --rl-updates 2 --vae-updates 1 \
  --out "$dir/donor" > /dev/null
cp "$dir/donor/checkpoints/latest.ckpt" "$dir/other/checkpoints/"
if "$bin" "$dir/other" "$iterations" --resume > "$dir/other.log" 2>&1; then echo "FAIL: foreign checkpoint resumed"; exit 1; fi
grep -q "another configuration" "$dir/other.log" || { cat "$dir/other.log"; echo "FAIL: no clear refusal"; exit 1; }
echo "1 passed, 0 failed"
