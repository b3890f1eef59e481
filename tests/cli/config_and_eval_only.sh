#!/usr/bin/env bash
# JSON configs and evaluation-only runs of an example, end to end:
# - a run's config.json replays it bit for bit (--config DIR/config.json: same eval.csv apart from
#   wall_seconds, same training state), and --dump-config of it gives it back unchanged;
# - flags override the file; unknown keys, wrong types and invalid values are refused with the key's
#   path and the value;
# - --eval-only RUN --episodes K evaluates the checkpoint with K episodes per meta-episode, writes
#   eval.csv, beliefs.csv and summary.json, leaves the run untouched and is deterministic;
# - tools/fingerprint.py gives a replay its run's digest, ignores timing fields, sees one ulp.
# Usage: config_and_eval_only.sh EXAMPLE_BINARY
set -euo pipefail
bin="$1"
root="$(cd "$(dirname "$0")/../.." && pwd)"
source "$(dirname "$0")/checks.sh"
strip_wall() { cut -d, -f1,2,4- "$1"; }
args=(--preset fast --seed 5 --iterations 2 --eval-every 1 --rl-updates 20 --vae-updates 2 --threads 1
      --checkpoint-every 2 --ood-radius 1.2)

"$bin" "${args[@]}" --out "$dir/a" > "$dir/a.log"
"$bin" --config "$dir/a/config.json" --out "$dir/b" > "$dir/b.log"
# metrics.jsonl: one line per iteration (block of updates) with every loss, gradient norm, and the
# finiteness flag; *_max is at least the block mean; the peak RSS is a plausible, non-decreasing byte count. Not a terminal: plain lines, no live line.
check "metrics.jsonl: one block per iteration with every statistic" 'python3 - "$dir/a/metrics.jsonl" <<"PY"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
keys = ["q_loss", "policy_loss", "alpha", "q_mean", "log_prob_mean", "critic_grad_norm", "policy_grad_norm",
        "transition_loss", "reward_loss", "inverse_loss", "dynamics_loss", "bisim_loss", "latent_kl",
        "latent_grad_norm", "state_encoder_grad_norm", "elbo_reconstruction", "elbo_kl", "elbo"]
ok = [l["iteration"] for l in lines] == [1, 2] and all(
    l["finite"] is True and l["rl_updates"] == 20 and l["vae_updates"] == 2
    and all(isinstance(l[k], float) for k in keys)
    and all(l[k + "_max"] >= l[k] for k in ["critic_grad_norm", "policy_grad_norm", "latent_grad_norm"])
    and isinstance(l["peak_rss_bytes"], int) and l["peak_rss_bytes"] > 1000000
    for l in lines) and lines[1]["peak_rss_bytes"] >= lines[0]["peak_rss_bytes"]
sys.exit(not ok)
PY'
check "not a terminal: no live progress line" '! grep -q $'"'"'\r'"'"' "$dir/a.log" && grep -q "iter" "$dir/a.log"'
# Not a terminal, with --progress-every 0: a plain progress line (newline, no carriage return) after
# every iteration that does not evaluate, with "last eval -" before the first evaluation; a negative
# interval is refused.
"$bin" --preset fast --seed 5 --iterations 3 --eval-every 3 --rl-updates 5 --vae-updates 1 --threads 1 \
  --progress-every 0 --out "$dir/plain" > "$dir/plain.log"
check "not a terminal, --progress-every 0: a plain line per iteration between evaluations" \
  '[ "$(grep -cE "^  iter [12]/3 \| [0-9]+ steps \| [0-9]+ steps/s \| ETA [0-9]+ s \| last eval -$" "$dir/plain.log")" = 2 ] && ! grep -q $'"'"'\r'"'"' "$dir/plain.log"'
expect_error "--progress-every below 0 refused" "invalid value '-1' for --progress-every (an integer >= 0)" \
  "$bin" --progress-every -1 --dump-config
if command -v script > /dev/null; then
  script -qec "$bin --preset fast --seed 5 --iterations 2 --eval-every 2 --rl-updates 5 --vae-updates 1 --threads 1 --out $dir/tty" /dev/null > "$dir/tty.log"
  check "on a terminal: a live line with speed and ETA" 'grep -q "steps/s | ETA" "$dir/tty.log"'
fi
check "replay: same eval.csv" 'diff <(strip_wall "$dir/a/eval.csv") <(strip_wall "$dir/b/eval.csv") > /dev/null'
check "replay: same training state" '[ "$("$bin" --checkpoint-digest "$dir/a")" = "$("$bin" --checkpoint-digest "$dir/b")" ]'
# tools/fingerprint.py: equal for a replay, blind to timing fields, changed by one statistic's last digit.
fp() { python3 "$root/tools/fingerprint.py" "$1" | cut -d' ' -f1; }
check "fingerprint: a replay has its run's fingerprint" '[ -n "$(fp "$dir/a")" ] && [ "$(fp "$dir/a")" = "$(fp "$dir/b")" ]'
python3 - "$dir/a" "$dir/fp" <<"PY"
import json, os, sys
src, dst = sys.argv[1], sys.argv[2]
for name, edit in (("timing", lambda r: dict(r, seconds_rl_updates=r["seconds_rl_updates"] + 1.0, peak_rss_bytes=1)),
                   ("value", lambda r: dict(r, q_loss=r["q_loss"] * (1 + 2 ** -52)))):
    os.makedirs(os.path.join(dst, name))
    rows = [l.rstrip("\n").split(",") for l in open(os.path.join(src, "eval.csv"))]
    if name == "timing":  # wall_seconds is the third column
        rows = rows[:1] + [r[:2] + ["0.5"] + r[3:] for r in rows[1:]]
    with open(os.path.join(dst, name, "eval.csv"), "w") as f:
        f.writelines(",".join(r) + "\n" for r in rows)
    lines = [json.loads(l) for l in open(os.path.join(src, "metrics.jsonl"))]
    lines[-1] = edit(lines[-1])
    with open(os.path.join(dst, name, "metrics.jsonl"), "w") as f:
        f.writelines(json.dumps(l) + "\n" for l in lines)
PY
check "fingerprint: timing fields do not count" '[ "$(fp "$dir/a")" = "$(fp "$dir/fp/timing")" ]'
check "fingerprint: one ulp of one statistic does" '[ "$(fp "$dir/a")" != "$(fp "$dir/fp/value")" ]'
check "replay: same config.json" 'cmp -s "$dir/a/config.json" "$dir/b/config.json"'
"$bin" --config "$dir/a/config.json" --dump-config > "$dir/dumped.json"
check "--dump-config of a config.json is that file" 'cmp -s "$dir/a/config.json" "$dir/dumped.json"'
"$bin" "${args[@]}" --dump-config > "$dir/flags.json"
check "--dump-config of the flags is the run's config.json" 'cmp -s "$dir/a/config.json" "$dir/flags.json"'
"$bin" "${args[@]}" --out "$dir/never" --dump-config > /dev/null
check "--dump-config writes no run folder" '[ ! -e "$dir/never" ]'
"$bin" --config "$dir/a/config.json" --iterations 7 --seed 9 --dump-config > "$dir/override.json"
check "flags override the file" 'python3 -c "import json,sys; c=json.load(open(sys.argv[1])); sys.exit(not (c[\"trainer\"][\"iterations\"] == 7 and c[\"run\"][\"seed\"] == 9 and c[\"trainer\"][\"agent\"][\"critic_optimizer\"][\"lr\"] == 3e-4))" "$dir/override.json"'
# A partial file: omitted keys keep the preset's values.
printf '{"run": {"preset": "reference"}, "trainer": {"agent": {"gamma": 0.5}}}\n' > "$dir/partial.json"
"$bin" --config "$dir/partial.json" --dump-config > "$dir/partial_full.json"
check "a partial file keeps the preset's other values" 'python3 -c "import json,sys; c=json.load(open(sys.argv[1])); t=c[\"trainer\"]; sys.exit(not (t[\"agent\"][\"gamma\"] == 0.5 and t[\"iterations\"] == 4000 and t[\"rl_updates_per_iteration\"] == 1000))" "$dir/partial_full.json"'

edit() {  # python expression on the loaded config `c`, written to $dir/bad.json
  python3 -c "import json,sys; c=json.load(open(sys.argv[1])); $1; json.dump(c, open(sys.argv[2], 'w'))" "$dir/a/config.json" "$dir/bad.json"
}
edit 'c["trainer"]["agent"]["critic_optimizer"]["lrr"] = 1e-3'
expect_error "unknown key named with its path" "trainer.agent.critic_optimizer.lrr: unknown key" "$bin" --config "$dir/bad.json" --dump-config
edit 'c["trainer"]["agent"]["critic_optimizer"]["lr"] = "fast"'
expect_error "wrong type named with its path and value" 'trainer.agent.critic_optimizer.lr: expected a number (or null for NaN), got "fast"' "$bin" --config "$dir/bad.json" --dump-config
edit 'c["trainer"]["agent"]["critic_optimizer"]["lr"] = -0.5'
expect_error "invalid value: the library's check, with the key" "got -0.5 (key trainer.agent.critic_optimizer.lr)" "$bin" --config "$dir/bad.json" --dump-config
edit 'c["trainer"]["batch_per_task"] = 2.5'
expect_error "integer field given a fraction" "trainer.batch_per_task: expected an integer, got 2.5" "$bin" --config "$dir/bad.json" --dump-config
edit 'c["trainer"]["learner"]["belief"]["offset"] = "sideways"'
expect_error "unknown enum name" 'trainer.learner.belief.offset: expected one of none, outside, inside, got "sideways"' "$bin" --config "$dir/bad.json" --dump-config
edit 'c["tasks"]["task_set"]["num_train"] = 99'
expect_error "task-set check with its key" "(key tasks.task_set.num_train)" "$bin" --config "$dir/bad.json" --dump-config
edit 'c["environment"] = "HalfCheetahVel"'
expect_error "another environment's config" 'environment: "HalfCheetahVel" is not this program' "$bin" --config "$dir/bad.json" --dump-config
printf '{"trainer": ' > "$dir/broken.json"
expect_error "malformed JSON" "is not valid JSON" "$bin" --config "$dir/broken.json" --dump-config
expect_error "a run folder is never overwritten" "exists and is not empty" "$bin" --config "$dir/a/config.json" --out "$dir/a"

# Evaluation only.
before=$(sha256sum "$dir/a/checkpoints/latest.ckpt" "$dir/a/eval.csv" "$dir/a/config.json" | sha256sum)
"$bin" --eval-only "$dir/a" --episodes 3 --threads 1 > "$dir/e1.log"
out="$dir/a/eval_only_3ep"
check "eval-only writes its files" '[ -s "$out/eval.csv" ] && [ -s "$out/beliefs.csv" ] && [ -s "$out/summary.json" ]'
check "eval-only: 3 episodes per meta-episode" 'head -1 "$out/eval.csv" | grep -q "return_ep3$"'
check "eval-only: eval and OOD rows" '[ "$(cut -d, -f4 "$out/eval.csv" | tail -n +2 | tr "\n" " ")" = "eval ood_1.2 " ]'
check "eval-only: the checkpoint's iteration" '[ "$(tail -1 "$out/eval.csv" | cut -d, -f1)" = 2 ]'
check "eval-only dump: episodes 0..2 of 60 steps on 20 eval + 20 OOD tasks" 'python3 - "$out/beliefs.csv" <<"EOF"
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
ok = len(rows) == 40 * 3 * 60
ok = ok and {r["episode"] for r in rows} == {"0", "1", "2"} and {r["split"] for r in rows} == {"eval", "ood-1.2"}
ok = ok and max(int(r["step"]) for r in rows) == 59 and all(k in rows[0] for k in ("task_0", "mu_r_9", "logvar_l_9", "mu_mix_0"))
sys.exit(not ok)
EOF'
check "eval-only leaves the run untouched" '[ "$before" = "$(sha256sum "$dir/a/checkpoints/latest.ckpt" "$dir/a/eval.csv" "$dir/a/config.json" | sha256sum)" ]'
"$bin" --eval-only "$dir/a/checkpoints/latest.ckpt" --episodes 3 --threads 1 --out "$dir/e2" > "$dir/e2.log"
check "eval-only is deterministic (file or folder)" 'cmp -s "$out/beliefs.csv" "$dir/e2/beliefs.csv" && cmp -s "$out/eval.csv" "$dir/e2/eval.csv"'
expect_error "eval-only does not overwrite" "exists and is not empty" "$bin" --eval-only "$dir/a" --episodes 3
"$bin" --eval-only "$dir/a" --threads 1 --out "$dir/e3" > /dev/null
# One start-state draw per meta-episode: the first 2 episodes of a 3-episode evaluation are the
# 2-episode evaluation (same start states and actions, so the same rows and per-episode returns).
check "the first 2 of 3 episodes are the 2-episode evaluation" 'diff <(awk -F, "NR == 1 || \$6 < 2" "$out/beliefs.csv") "$dir/e3/beliefs.csv" > /dev/null && [ "$(cut -d, -f7,8 "$out/eval.csv")" = "$(cut -d, -f7,8 "$dir/e3/eval.csv")" ]'
# --export-policy: the checkpoint's policy as a standard-library-only header whose first action on
# the first eval task equals the dumped one (the prior belief; the dumped state has 7 digits).
"$bin" --eval-only "$dir/a" --threads 1 --out "$dir/e4" --export-policy "$dir/exported.hpp" > "$dir/e4.log"
check "export: the header names its namespace after the file" 'grep -q "^namespace exported {" "$dir/exported.hpp"'
cat > "$dir/use_policy.cpp" <<'CPP'
#include "exported.hpp"
#include <cstdio>
#include <cstdlib>
int main(int argc, char** argv) {
  exported::State s;
  exported::reset(s);
  exported::real obs[exported::obs_dim], action[exported::action_dim];
  for (int i = 0; i < exported::obs_dim && i + 1 < argc; ++i) obs[i] = exported::real(std::atof(argv[i + 1]));
  exported::act(s, obs, action);
  for (int i = 0; i < exported::action_dim; ++i) std::printf("%.9g\n", double(action[i]));
}
CPP
check "export: the header compiles with the standard library only" '${CXX:-c++} -std=c++17 -O1 "$dir/use_policy.cpp" -o "$dir/use_policy"'
state=$(python3 -c "import csv,sys; r=next(csv.DictReader(open(sys.argv[1]))); print(' '.join(r['state_%d' % i] for i in range(3)))" "$dir/e4/beliefs.csv")
check "export: its first action matches the dump" 'python3 -c "import csv,sys; r=next(csv.DictReader(open(sys.argv[1]))); a=[float(x) for x in sys.argv[2:]]; sys.exit(not all(abs(a[i] - float(r[\"action_%d\" % i])) < 1e-4 for i in range(2)))" "$dir/e4/beliefs.csv" $("$dir/use_policy" $state)'
expect_error "export: an existing header is not overwritten" "exists; choose another or pass --overwrite" "$bin" --eval-only "$dir/a" --out "$dir/e5" --export-policy "$dir/exported.hpp"
expect_error "--episodes needs --eval-only" "--episodes is for --eval-only" "$bin" --episodes 3
expect_error "resume keeps its config" "only --threads, --checkpoint-every and --progress-every" "$bin" --resume "$dir/a" --seed 3
# A checkpoint copied into another run's folder is not resumed (its config is not the folder's).
"$bin" --preset fast --seed 6 --iterations 1 --rl-updates 2 --vae-updates 1 --threads 1 --out "$dir/c" > /dev/null
mkdir -p "$dir/c/checkpoints"
cp "$dir/a/checkpoints/latest.ckpt" "$dir/c/checkpoints/latest.ckpt"
expect_error "resume refuses another run's checkpoint" "was not written by the run whose config.json is" "$bin" --resume "$dir/c"
# --overwrite replaces the earlier run's outputs, its checkpoints and dumps included: nothing of it
# can be resumed or evaluated afterwards.
"$bin" --preset fast --seed 7 --iterations 1 --rl-updates 2 --vae-updates 1 --threads 1 --out "$dir/c" --overwrite > /dev/null
check "--overwrite removes the earlier run's checkpoints" '[ ! -e "$dir/c/checkpoints" ]'
expect_error "an overwritten run cannot be resumed" "cannot resume" "$bin" --resume "$dir/c"

# Bad flags (CLI11, examples/common/cli.hpp): exit status 2 and a message naming the flag and the
# value; --help exits 0.
expect_flag_error() {  # expected text, flags... (after --dump-config: an accepted one writes nothing)
  local text="$1" rc=0
  shift
  "$bin" --dump-config "$@" > "$dir/err.log" 2>&1 || rc=$?
  if [ "$rc" = 2 ] && grep -qF -- "$text" "$dir/err.log"; then echo "ok: refused: $*"; else
    echo "FAIL: $* (exit $rc, expected 2 and '$text' in:)"; cat "$dir/err.log"; fails=$((fails + 1)); fi
}
expect_flag_error "invalid value 'abc' for --seed (an integer >= 0)" --seed abc
expect_flag_error "invalid value '+5' for --seed (an integer >= 0)" --seed +5
expect_flag_error "invalid value '0' for --iterations (an integer >= 1)" --iterations 0
expect_flag_error "invalid value '-2' for --rl-updates (an integer >= 0)" --rl-updates -2
expect_flag_error "invalid value '257' for --threads (an integer from 1 to 256" --threads 257
expect_flag_error "invalid value 'slow' for --preset (one of fast, reference, native)" --preset slow
expect_flag_error "invalid value 'sideways' for --ablation (one of none, latent-off," --ablation sideways
expect_flag_error "invalid value 'fp16' for --products (one of float32, bfloat16)" --products fp16
expect_flag_error "invalid value '' for --out (a non-empty path)" --out ""
expect_flag_error "invalid value '-1' for --ood-radius (a positive number)" --ood-radius -1
expect_flag_error "--seed given 2 times (it is not repeatable)" --seed 1 --seed 2
expect_flag_error "unknown flag --bogus" --bogus 3
expect_flag_error "unexpected argument 'stray'" stray
expect_flag_error "missing value after --eval-every" --eval-every
expect_flag_error "--resume, --eval-only and --config exclude each other" --eval-only "$dir/a" --config "$dir/a/config.json"
check "--help: CLI11's help, exit 0" '"$bin" --help > "$dir/help.log" && grep -q "^Usage: " "$dir/help.log" && grep -q -- "--ood-radius" "$dir/help.log"'

echo "$fails failed"
[ "$fails" -eq 0 ]
