#!/usr/bin/env bash
# The RL² baseline through an example (docs/baselines.md, "RL²"):
# - --algorithm rl2 with a SimBelief preset (matched): the run line, config.json's run.algorithm and
#   RL²'s trainer section, summary.json's algorithm and variant (recurrent-sac-matched);
# - metrics.jsonl reports the recurrent SAC's losses; one thread or two: the same digest;
# - the belief dumps hold the actor's recurrent state (h_0.. columns);
# - --preset native holds pomdp-baselines' values; an ablation and --vae-updates are refused naming them;
# - an RL² run killed after a checkpoint resumes to the same digest as the whole run.
# Usage: rl2.sh EXAMPLE_BINARY
set -euo pipefail
bin="$1"
root="$(cd "$(dirname "$0")/../.." && pwd)"
source "$(dirname "$0")/checks.sh"
common=(--algorithm rl2 --preset fast --seed 4 --eval-every 1 --rl-updates 4)
"$bin" "${common[@]}" --iterations 2 --threads 2 --dump-beliefs --out "$dir/rl2" > "$dir/rl2.log"
"$bin" "${common[@]}" --iterations 2 --threads 1 --dump-beliefs --out "$dir/rl2_1t" > /dev/null
check "the run line names the algorithm" 'grep -q "^RL2 (recurrent SAC), PointRobotSparse, preset fast" "$dir/rl2.log"'
check "one thread or two: the same bits" '[ "$(digest "$dir/rl2")" = "$(digest "$dir/rl2_1t")" ]'
check "labels and RL²'s trainer section" 'python3 - "$dir" <<"PY"
import json, sys
d = sys.argv[1]
c = json.load(open(d + "/rl2/config.json"))
s = json.load(open(d + "/rl2/summary.json"))
t = c["trainer"]
a = t["agent"]
ok = (c["run"]["algorithm"] == "rl2" and "learner" not in t and a["actor"]["trunk"]["hidden_dim"] == 128
      and a["actor"]["trunk"]["action_embedding"] == 0 and a["critic"]["shortcut_embedding"] == 40
      and a["auto_entropy"] is False and a["alpha"] == 0.01 and t["batch_transitions"] == 1024
      and t["initial_rollouts_per_task"] == 5 and t["rollouts_per_iteration"] == 25
      and s["algorithm"] == "rl2" and s["variant"] == "recurrent-sac-matched")
sys.exit(0 if ok else 1)
PY'
check "metrics: the recurrent SAC's losses, no VAE" 'python3 - "$dir/rl2/metrics.jsonl" <<"PY"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
ok = len(lines) == 2 and all(l["q_loss"] > 0 and l["critic_grad_norm"] > 0 and l["policy_grad_norm"] > 0
                             and "elbo" not in l and l["rl_updates"] == 4 for l in lines)
sys.exit(0 if ok else 1)
PY'
check "the dumps hold the recurrent state" 'head -1 "$dir/rl2/dumps/beliefs_iter000002.csv" | grep -q ",h_0,.*,h_127$"'
"$bin" --algorithm rl2 --preset native --dump-config > "$dir/native.json"
check "native: pomdp-baselines' point-robot values" 'python3 - "$dir/native.json" <<"PY"
import json, sys
t = json.load(open(sys.argv[1]))["trainer"]
a = t["agent"]
ok = (a["auto_entropy"] is True and a["actor_optimizer"]["lr"] == 3e-4 and a["gamma"] == 0.9
      and a["actor"]["policy"]["net"]["hidden"] == [128, 128] and a["critic"]["trunk"]["reward_embedding"] == 8
      and t["rl_updates_per_iteration"] == 1000 and t["iterations"] == 500 and t["batch_sequences"] == 32)
sys.exit(0 if ok else 1)
PY'
expect_error "an ablation is refused naming it" 'run.ablation: "latent-off" is an ablation of SimBelief' \
  "$bin" --algorithm rl2 --ablation latent-off --dump-config
expect_error "--export-policy is refused before training" 'this trainer'"'"'s policy cannot be exported' \
  "$bin" --algorithm rl2 --iterations 1 --export-policy "$dir/rl2_policy.hpp" --out "$dir/export_refused"
check "nothing was trained or written" '[ ! -e "$dir/export_refused/eval.csv" ]'
expect_error "--vae-updates is refused" '--vae-updates: RL2 (recurrent SAC) has no VAE' "$bin" --algorithm rl2 --vae-updates 3 --dump-config
"$bin" "${common[@]}" --threads 2 --iterations 4 --out "$dir/whole" > /dev/null
killed_and_resumed "$bin" "$dir/resumed" "${common[@]}" --threads 2 --iterations 4
check "the resume started from a checkpoint" 'grep -q "resumed from" "$dir/resumed.resume.log"'
check "the resumed run is RL²" 'grep -q "^RL2 (recurrent SAC), " "$dir/resumed.resume.log"'
check "an RL² run killed after a checkpoint resumes: same digest as the whole run" '[ "$(digest "$dir/resumed")" = "$(digest "$dir/whole")" ]'
finish_checks
echo "all RL2 checks passed"
