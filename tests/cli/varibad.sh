#!/usr/bin/env bash
# The VariBAD baseline through an example (docs/baselines.md, "VariBAD"):
# - --algorithm varibad with a SimBelief preset (matched) computes exactly what SimBelief computes
#   with the latent-off ablation: the same metrics.jsonl and eval.csv digest (tools/fingerprint.py);
#   only the labels differ (config.json's run.algorithm, summary.json's algorithm and variant);
# - its policy input is [o, mu_r, logvar_r]: no latent-belief statistic moves (all zero);
# - --preset native gives BOReL's own values (K = 5, no gradient clipping, latent belief off);
# - a native preset without a baseline, and an unknown algorithm, are refused naming the value;
# - a VariBAD run resumes from its checkpoint with its labels.
# Usage: varibad.sh EXAMPLE_BINARY
set -euo pipefail
bin="$1"
root="$(cd "$(dirname "$0")/../.." && pwd)"
source "$(dirname "$0")/checks.sh"
common=(--preset fast --seed 4 --eval-every 1 --rl-updates 20 --vae-updates 2 --threads 2)
args=("${common[@]}" --iterations 2)

"$bin" "${args[@]}" --algorithm varibad --out "$dir/varibad" > "$dir/varibad.log"
"$bin" "${args[@]}" --ablation latent-off --out "$dir/latent_off" > "$dir/latent_off.log"
"$bin" "${args[@]}" --out "$dir/simbelief" > "$dir/simbelief.log"
check "varibad (matched) computes the latent-off ablation's bits" '[ "$(digest "$dir/varibad")" = "$(digest "$dir/latent_off")" ]'
check "and not SimBelief's" '[ "$(digest "$dir/varibad")" != "$(digest "$dir/simbelief")" ]'
check "the run line names the algorithm" 'grep -q "^VariBAD (off-policy), PointRobotSparse, preset fast" "$dir/varibad.log"'
check "labels: config.json run.algorithm, summary.json algorithm and variant" 'python3 - "$dir" <<"PY"
import json, sys
d = sys.argv[1]
c = json.load(open(d + "/varibad/config.json"))
s = json.load(open(d + "/varibad/summary.json"))
t = json.load(open(d + "/simbelief/summary.json"))
ok = (c["run"]["algorithm"] == "varibad" and c["trainer"]["learner"]["latent_belief"] is False
      and s["algorithm"] == "varibad" and s["variant"] == "sac-matched" and s["preset"] == "fast"
      and t["algorithm"] == "simbelief" and t["variant"] == "sac")
sys.exit(0 if ok else 1)
PY'
check "no latent-belief loss is trained" 'python3 - "$dir/varibad/metrics.jsonl" <<"PY"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
keys = ["dynamics_loss", "bisim_loss", "latent_kl", "latent_grad_norm"]
sys.exit(0 if lines and all(l[k] == 0 for l in lines for k in keys) and all(l["elbo"] > 0 for l in lines) else 1)
PY'
"$bin" --algorithm varibad --preset native --dump-config > "$dir/native.json"
check "native: BOReL's values (K 5, no clipping, latent belief off, reference schedule)" 'python3 - "$dir/native.json" <<"PY"
import json, sys
c = json.load(open(sys.argv[1]))
t = c["trainer"]
ok = (c["run"]["algorithm"] == "varibad" and c["run"]["preset"] == "native" and c["run"]["eval_every"] == 20
      and t["learner"]["vae"]["encoder"]["latent_dim"] == 5 and t["agent"]["grad_clip_value"] == 0
      and t["learner"]["latent_belief"] is False and t["iterations"] == 4000 and t["rl_updates_per_iteration"] == 1000)
sys.exit(0 if ok else 1)
PY'
expect_error "native without a baseline is refused" 'run.preset: "native" is a baseline' "$bin" --preset native --dump-config
expect_error "an unknown algorithm is refused naming it" "invalid value 'pearl-x' for --algorithm" "$bin" --algorithm pearl-x
printf '{"run": {"algorithm": "hyper"}}\n' > "$dir/bad.json"
expect_error "an unknown algorithm in a config file is refused naming the key" 'run.algorithm: unknown algorithm "hyper"' \
  "$bin" --config "$dir/bad.json" --dump-config
"$bin" "${common[@]}" --algorithm varibad --iterations 6 --out "$dir/whole" > /dev/null
killed_and_resumed "$bin" "$dir/resumed" "${common[@]}" --algorithm varibad --iterations 6
check "the resume started from a checkpoint" 'grep -q "resumed from" "$dir/resumed.resume.log"'
check "a VariBAD run killed after a checkpoint resumes: same digest as the whole run" '[ "$(digest "$dir/resumed")" = "$(digest "$dir/whole")" ]'
finish_checks
echo "all VariBAD checks passed"
