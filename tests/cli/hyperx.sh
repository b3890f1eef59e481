#!/usr/bin/env bash
# The HyperX baseline through an example (docs/baselines.md, "HyperX"):
# - --algorithm hyperx with a SimBelief preset (matched): VariBAD's learner with the bonuses, named
#   in config.json (trainer.learner.exploration) and summary.json (algorithm, variant);
# - metrics.jsonl reports the bonuses, the anneal's weight and the RND loss; no latent-belief loss;
# - the bonuses change training (not VariBAD's bits); reruns and a second thread give the same bits;
# - --preset native is VariBAD's native values with the bonuses; a bad bonus value is refused naming
#   its key;
# - a HyperX run killed after a checkpoint resumes to the same digest as the whole run.
# Usage: hyperx.sh EXAMPLE_BINARY
set -euo pipefail
bin="$1"
root="$(cd "$(dirname "$0")/../.." && pwd)"
source "$(dirname "$0")/checks.sh"
common=(--preset fast --seed 4 --eval-every 1 --rl-updates 20 --vae-updates 2)
args=("${common[@]}" --iterations 3)

"$bin" "${args[@]}" --threads 2 --algorithm hyperx --out "$dir/hyperx" > "$dir/hyperx.log"
"$bin" "${args[@]}" --threads 1 --algorithm hyperx --out "$dir/hyperx_1t" > /dev/null
"$bin" "${args[@]}" --threads 2 --algorithm varibad --out "$dir/varibad" > /dev/null
check "the run line names the algorithm" 'grep -q "^HyperX (off-policy), PointRobotSparse, preset fast" "$dir/hyperx.log"'
check "one thread or two: the same bits" '[ "$(digest "$dir/hyperx")" = "$(digest "$dir/hyperx_1t")" ]'
check "the bonuses change training: not VariBAD's bits" '[ "$(digest "$dir/hyperx")" != "$(digest "$dir/varibad")" ]'
check "labels and the bonus settings in config.json and summary.json" 'python3 - "$dir" <<"PY"
import json, sys
d = sys.argv[1]
c = json.load(open(d + "/hyperx/config.json"))
s = json.load(open(d + "/hyperx/summary.json"))
l = c["trainer"]["learner"]
ok = (c["run"]["algorithm"] == "hyperx" and l["latent_belief"] is False
      and l["exploration"]["hyper_state_weight"] == 0.01 and l["exploration"]["vae_error_weight"] == 0.1
      and l["exploration"]["rnd"]["output_dim"] == 128
      and s["algorithm"] == "hyperx" and s["variant"] == "sac-matched" and s["preset"] == "fast")
sys.exit(0 if ok else 1)
PY'
check "metrics: positive bonuses, the anneal's weight falling from 1, an RND loss, no latent-belief loss" 'python3 - "$dir/hyperx/metrics.jsonl" <<"PY"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
ok = len(lines) == 3
for l in lines:
    ok = ok and l["hyper_state_bonus"] > 0 and l["vae_error_bonus"] > 0 and l["intrinsic_reward"] > 0
    ok = ok and 0 < l["bonus_weight"] <= 1 + 1e-9 and l["rnd_loss"] > 0 and l["bisim_loss"] == 0 and l["latent_kl"] == 0
w = [l["bonus_weight"] for l in lines]
sys.exit(0 if ok and abs(w[0] - 1) < 1e-9 and w[0] > w[1] > w[2] else 1)  # a mean of 1s over the updates
PY'
"$bin" --algorithm hyperx --preset native --dump-config > "$dir/native.json"
check "native: VariBAD's native values (K 5, no clipping) with the bonuses" 'python3 - "$dir/native.json" <<"PY"
import json, sys
c = json.load(open(sys.argv[1]))
t = c["trainer"]
ok = (c["run"]["algorithm"] == "hyperx" and c["run"]["preset"] == "native"
      and t["learner"]["vae"]["encoder"]["latent_dim"] == 5 and t["agent"]["grad_clip_value"] == 0
      and t["learner"]["exploration"]["vae_error_weight"] == 0.1 and t["iterations"] == 4000)
sys.exit(0 if ok else 1)
PY'
python3 - "$dir/hyperx/config.json" "$dir/bad.json" <<"PY"
import json, sys
c = json.load(open(sys.argv[1]))
c["trainer"]["learner"]["exploration"]["hyper_state_weight"] = -1
json.dump(c, open(sys.argv[2], "w"))
PY
expect_error "a negative bonus weight is refused naming its key" 'exploration.hyper_state_weight' \
  "$bin" --config "$dir/bad.json" --dump-config
"$bin" "${common[@]}" --threads 2 --algorithm hyperx --iterations 6 --out "$dir/whole" > /dev/null
killed_and_resumed "$bin" "$dir/resumed" "${common[@]}" --threads 2 --algorithm hyperx --iterations 6
check "the resume started from a checkpoint" 'grep -q "resumed from" "$dir/resumed.resume.log"'
check "the resumed run is HyperX" 'grep -q "^HyperX (off-policy)" "$dir/resumed.resume.log"'
check "a HyperX run killed after a checkpoint resumes: same digest as the whole run" '[ "$(digest "$dir/resumed")" = "$(digest "$dir/whole")" ]'
finish_checks
echo "all HyperX checks passed"
