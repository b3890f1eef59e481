#!/usr/bin/env bash
# The headline acceptance run (label `slow`, not in the default run): the `fast` preset, seed 1,
# 2 threads, the full 250 iterations with the OOD sets of docs/results.md; its final eval success must
# reach 0.9 (a random policy reaches about 0.3, see the `learning` test). About 10 minutes on 2 cores.
# Usage: fast_preset.sh EXAMPLE_BINARY
set -euo pipefail
bin="$1"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$bin" --preset fast --seed 1 --threads 2 --out "$dir/run" --ood-radius 1.1 --ood-radius 1.2 | tee "$dir/run.log"
python3 - "$dir/run/summary.json" <<"PY"
import json, sys
s = json.load(open(sys.argv[1]))
print(f"fast preset, seed 1: iterations {s['iterations']}, eval success {s['eval_success']:.2f}, "
      f"train success {s['train_success']:.2f}, OOD {s['ood']}, {s['wall_seconds']:.0f} s")
ok = s["iterations"] == 250 and s["eval_success"] >= 0.9
print("1 passed, 0 failed" if ok else "FAIL: final eval success below 0.9")
sys.exit(not ok)
PY
