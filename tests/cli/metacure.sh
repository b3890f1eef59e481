#!/usr/bin/env bash
# The MetaCURE baseline through an example (docs/baselines.md, "MetaCURE"):
# - --algorithm metacure with a SimBelief preset (matched): the run line, config.json's run.algorithm
#   and MetaCURE's trainer section, summary.json's algorithm and variant (shared-sac-gru-matched);
# - metrics.jsonl reports the encoder, the predictors, the intrinsic reward and both critics;
#   one thread or two: the same digest;
# - the belief dumps hold the belief and the z acted on (mu, var, z columns);
# - --preset native holds MetaCURE's values; B other than E H, an ablation, --export-policy and
#   --vae-updates are refused naming them;
# - a MetaCURE run killed after a checkpoint resumes to the same digest as the whole run.
# Usage: metacure.sh EXAMPLE_BINARY
set -euo pipefail
bin="$1"
root="$(cd "$(dirname "$0")/../.." && pwd)"
source "$(dirname "$0")/checks.sh"
common=(--algorithm metacure --preset fast --seed 4 --eval-every 1 --rl-updates 4)
"$bin" "${common[@]}" --iterations 2 --threads 2 --dump-beliefs --out "$dir/mc" > "$dir/mc.log"
"$bin" "${common[@]}" --iterations 2 --threads 1 --dump-beliefs --out "$dir/mc_1t" > /dev/null
check "the run line names the algorithm" 'grep -q "^MetaCURE, PointRobotSparse, preset fast" "$dir/mc.log"'
check "one thread or two: the same bits" '[ "$(digest "$dir/mc")" = "$(digest "$dir/mc_1t")" ]'
check "labels and MetaCURE's trainer section" 'python3 - "$dir" <<"PY"
import json, sys
d = sys.argv[1]
c = json.load(open(d + "/mc/config.json"))
s = json.load(open(d + "/mc/summary.json"))
t = c["trainer"]
ok = (c["run"]["algorithm"] == "metacure" and "learner" not in t and t["encoder"]["trunk"]["hidden_dim"] == 128
      and t["encoder"]["latent_dim"] == 10 and t["exploration_episodes"] == 1 and t["batch_per_task"] == 0
      and t["exploration"]["alpha"] == 0.01 and t["reward_scale"] == 100 and t["kl"] == "code"
      and t["post_belief"] == "shifted" and t["exploration_rollouts"] == 5 and t["initial_exploration_rollouts"] == 5
      and s["algorithm"] == "metacure" and s["variant"] == "shared-sac-gru-matched")
sys.exit(0 if ok else 1)
PY'
check "metrics: the encoder, the predictors, the intrinsic reward and both critics" 'python3 - "$dir/mc/metrics.jsonl" <<"PY"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
ok = len(lines) == 2 and all(l["q_loss"] > 0 and l["exploration_q_loss"] > 0 and l["encoder_kl"] > 0
                             and l["encoder_grad_norm"] > 0 and l["reward_prediction"] > 0
                             and "intrinsic_reward" in l and "elbo" not in l and l["rl_updates"] == 4 for l in lines)
sys.exit(0 if ok else 1)
PY'
check "the dumps hold the belief and z" 'head -1 "$dir/mc/dumps/beliefs_iter000002.csv" | grep -q ",z_9$"'
"$bin" --algorithm metacure --preset native --dump-config > "$dir/native.json"
check "native: MetaCURE's point-robot values" 'python3 - "$dir/native.json" <<"PY"
import json, sys
t = json.load(open(sys.argv[1]))["trainer"]
ok = (t["exploitation"]["critic"]["net"]["hidden"] == [300, 300, 300] and t["predictor"]["hidden"] == [300, 300, 300]
      and t["kl_weight"] == 1e-3 and t["intrinsic_weight"] == 0.2 and t["reward_prediction_scale"] == 10
      and t["iterations"] == 3000 and t["exploration_rollouts"] == 4 and t["encoder"]["latent_dim"] == 5)
sys.exit(0 if ok else 1)
PY'
printf '{"trainer": {"batch_per_task": 64}}' > "$dir/bad_b.json"
expect_error "B other than E H is refused" 'batch_per_task must equal the exploration meta-episode'"'"'s length E H = 60' \
  "$bin" --algorithm metacure --config "$dir/bad_b.json" --iterations 1 --out "$dir/bad_b"
expect_error "an ablation is refused naming it" 'run.ablation: "latent-off" is an ablation of SimBelief' \
  "$bin" --algorithm metacure --ablation latent-off --dump-config
expect_error "--export-policy is refused before training" 'this trainer'"'"'s policy cannot be exported' \
  "$bin" --algorithm metacure --iterations 1 --export-policy "$dir/mc_policy.hpp" --out "$dir/export_refused"
check "nothing was trained or written" '[ ! -e "$dir/export_refused/eval.csv" ]'
expect_error "--vae-updates is refused" '--vae-updates: MetaCURE has no VAE' "$bin" --algorithm metacure --vae-updates 3 --dump-config
"$bin" "${common[@]}" --threads 2 --iterations 4 --out "$dir/whole" > /dev/null
killed_and_resumed "$bin" "$dir/resumed" "${common[@]}" --threads 2 --iterations 4
check "the resume started from a checkpoint" 'grep -q "resumed from" "$dir/resumed.resume.log"'
check "the resumed run is MetaCURE" 'grep -q "^MetaCURE, " "$dir/resumed.resume.log"'
check "a MetaCURE run killed after a checkpoint resumes: same digest as the whole run" '[ "$(digest "$dir/resumed")" = "$(digest "$dir/whole")" ]'
finish_checks
echo "all MetaCURE checks passed"
