#!/usr/bin/env bash
# The headline acceptance run (label `slow`, not in the default run), exactly as the acceptance
# states it: the `fast` preset, seeds 1, 2, 3, 2 threads, the full 300 iterations with the OOD sets of
# docs/results.md, one run at a time; the mean final eval success over the three seeds must reach 0.9
# and each run must take at most 20 minutes (a random policy reaches about 0.3, see the `learning`
# test). Each seed's figures are printed. About 37 minutes on the 2-core Ice Lake machine (12.0-12.5
# minutes per run; the 250-iteration preset took 6.1-6.2 minutes per run on Zen 5).
# Usage: fast_preset.sh EXAMPLE_BINARY
set -euo pipefail
bin="$1"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
seeds=(1 2 3)
for seed in "${seeds[@]}"; do
  "$bin" --preset fast --seed "$seed" --threads 2 --out "$dir/s$seed" --ood-radius 1.1 --ood-radius 1.2 \
    | tee "$dir/s$seed.log"
done
python3 - "$dir" "${seeds[@]}" <<"PY"
import json, statistics, sys
seeds = sys.argv[2:]
runs = [json.load(open(f"{sys.argv[1]}/s{seed}/summary.json")) for seed in seeds]
for seed, s in zip(seeds, runs):
    print(f"fast preset, seed {seed}: iterations {s['iterations']}, eval success {s['eval_success']:.2f}, "
          f"train success {s['train_success']:.2f}, OOD {s['ood']}, {s['wall_seconds']:.0f} s")
success = [s["eval_success"] for s in runs]
mean, spread = statistics.mean(success), statistics.stdev(success)
print(f"mean final eval success {mean:.3f} +- {spread:.3f} (seeds {', '.join(seeds)})")
failures = []
if any(s["iterations"] != 300 for s in runs):
    failures.append("a run did not reach 300 iterations")
if mean < 0.9:
    failures.append(f"mean final eval success {mean:.3f} below 0.9")
if any(s["wall_seconds"] > 1200 for s in runs):
    failures.append("a run took more than 20 minutes")
print("1 passed, 0 failed" if not failures else "FAIL: " + "; ".join(failures))
sys.exit(bool(failures))
PY
