#!/usr/bin/env bash
# The PEARL baseline through an example (docs/baselines.md, "PEARL"):
# - --algorithm pearl with a SimBelief preset (matched): the run line, config.json's run.algorithm and
#   PEARL's trainer section, summary.json's algorithm and variant (shared-sac-matched);
# - metrics.jsonl reports the encoder's KL, posterior variance and gradient norm;
# - one thread or two: the same digest;
# - --preset native holds oyster's values; an ablation and --vae-updates are refused naming them;
# - a PEARL run killed after a checkpoint resumes to the same digest as the whole run.
# Usage: pearl.sh EXAMPLE_BINARY
set -euo pipefail
bin="$1"
root="$(cd "$(dirname "$0")/../.." && pwd)"
source "$(dirname "$0")/checks.sh"
common=(--algorithm pearl --preset fast --seed 4 --eval-every 1 --rl-updates 10)
"$bin" "${common[@]}" --iterations 2 --threads 2 --out "$dir/pearl" > "$dir/pearl.log"
"$bin" "${common[@]}" --iterations 2 --threads 1 --out "$dir/pearl_1t" > /dev/null
check "the run line names the algorithm" 'grep -q "^PEARL, PointRobotSparse, preset fast" "$dir/pearl.log"'
check "one thread or two: the same bits" '[ "$(digest "$dir/pearl")" = "$(digest "$dir/pearl_1t")" ]'
check "labels and PEARL's trainer section" 'python3 - "$dir" <<"PY"
import json, sys
d = sys.argv[1]
c = json.load(open(d + "/pearl/config.json"))
s = json.load(open(d + "/pearl/summary.json"))
t = c["trainer"]
ok = (c["run"]["algorithm"] == "pearl" and "learner" not in t and t["encoder"]["latent_dim"] == 10
      and t["encoder"]["net"]["hidden"] == [128, 128] and t["context_batch"] == 128
      and t["initial_episodes"] == 10 and t["prior_episodes"] + t["posterior_episodes"] == 10
      and s["algorithm"] == "pearl" and s["variant"] == "shared-sac-matched")
sys.exit(0 if ok else 1)
PY'
check "metrics: the encoder's KL, posterior variance and gradient norm" 'python3 - "$dir/pearl/metrics.jsonl" <<"PY"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
ok = len(lines) == 2 and all(l["encoder_kl"] > 0 and 0 < l["posterior_variance"] and l["encoder_grad_norm"] > 0
                             and l["q_loss"] >= 0 and "elbo" not in l for l in lines)
sys.exit(0 if ok else 1)
PY'
"$bin" --algorithm pearl --preset native --dump-config > "$dir/native.json"
check "native: oyster's sparse point-robot values" 'python3 - "$dir/native.json" <<"PY"
import json, sys
t = json.load(open(sys.argv[1]))["trainer"]
ok = (t["encoder"]["net"]["hidden"] == [200, 200, 200] and t["encoder"]["latent_dim"] == 5
      and t["agent"]["critic"]["net"]["hidden"] == [300, 300, 300] and t["context_batch"] == 1024
      and t["posterior_episodes"] == 15 and t["iterations"] == 500 and t["agent"]["alpha"] == 0.01)
sys.exit(0 if ok else 1)
PY'
expect_error "an ablation is refused naming it" 'run.ablation: "latent-off" is an ablation of SimBelief' \
  "$bin" --algorithm pearl --ablation latent-off --dump-config
expect_error "--vae-updates is refused" '--vae-updates: PEARL has no VAE' "$bin" --algorithm pearl --vae-updates 3 --dump-config
"$bin" "${common[@]}" --threads 2 --iterations 5 --out "$dir/whole" > /dev/null
killed_and_resumed "$bin" "$dir/resumed" "${common[@]}" --threads 2 --iterations 5
check "the resume started from a checkpoint" 'grep -q "resumed from" "$dir/resumed.resume.log"'
check "the resumed run is PEARL" 'grep -q "^PEARL, " "$dir/resumed.resume.log"'
check "a PEARL run killed after a checkpoint resumes: same digest as the whole run" '[ "$(digest "$dir/resumed")" = "$(digest "$dir/whole")" ]'
finish_checks
echo "all PEARL checks passed"
