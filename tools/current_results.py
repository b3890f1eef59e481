#!/usr/bin/env python3
"""The current result of every suite and preset, as the Markdown table that opens docs/results.md.

Usage: tools/current_results.py [--experiments] [RESULTS_DIR]   (default: docs/results next to this tool)

Reads the raw run folders of the latest round of each suite and preset (CURRENT below: which
folders, on which machine and commit, with which command) and prints, per row: the final eval
success (sparse-success suites) or eval return (MuJoCo suites) as mean ± sample standard deviation
over seeds (summary.json), the mean of each run's last six evaluations averaged over seeds (eval.csv,
split "eval"), the out-of-distribution figures (summary.json "ood"), the wall time in minutes
(mean and max over seeds) and the seconds per iteration (wall, and the RL updates alone), then the
numbered commands. The machine and the commit are not in the run folders; they come from CURRENT,
which copies them from the history (docs/history/results-rounds.md). When a new round lands, point
its CURRENT entry at the new folders and rerun this tool. --experiments prints the rows of
EXPERIMENTS (runs of a non-default build) instead. Exits 1 when a listed folder is missing.
"""
import csv
import glob
import json
import os
import statistics
import sys

ZEN5_FAST = "Zen 5 4.44 GHz"
ZEN5_OLD = "Zen 5 3.61 GHz"
ZEN5_SLOW = "Zen 5 2.6 GHz"

POINT_FAST = ("./build/examples/point_robot_sparse --preset fast --seed S --threads 2 --ablation A "
              "--out results/zen5_r7_A_sS --ood-radius 1.1 --ood-radius 1.2   # A = none, latent-off; S = 1, 2, 3")
POINT_BASELINE = ("./build/examples/point_robot_sparse --algorithm A --preset fast --seed S --threads 1 "
                  "--out results/r8_A_fast_sS --ood-radius 1.1 --ood-radius 1.2   # A = hyperx, pearl; S = 1, 2, 3; "
                  "two runs side by side")
POINT_RL2 = ("./build/examples/point_robot_sparse --algorithm rl2 --preset fast --seed S --threads 1 "
             "--checkpoint-every 10 --out results/r9_rl2_fast_sS --ood-radius 1.1 --ood-radius 1.2   # S = 1, 2, 3; "
             "seed 1 beside builds, seeds 2 and 3 side by side")
POINT_METACURE = ("./build/examples/point_robot_sparse --algorithm metacure --preset fast --seed S --threads 1 "
                  "--checkpoint-every 10 --out results/r10_metacure_fast_sS --ood-radius 1.1 --ood-radius 1.2   "
                  "# S = 1, 2, 3; one after another, beside builds")
POINT_NOFC = ("./build-nofc/examples/point_robot_sparse --preset fast --seed S --threads 2 --ablation A "
              "--out results/zen5_nofc_A_sS --ood-radius 1.1 --ood-radius 1.2   # build: -DSIMBELIEF_FP_CONTRACT_OFF=ON")

# One entry per row: suite, preset (and what is special), run folders (globs under RESULTS_DIR),
# metric ("success" or "return"), machine, date, commit, command, and a note for the row's footnote.
CURRENT = [
    dict(suite="Point-Robot-Sparse", preset="`fast`, SimBelief (round 7)", runs=["zen5_r7_none_s*"],
         metric="success", machine=ZEN5_FAST, date="2026-12-24", commit="090dafe", command=POINT_FAST),
    dict(suite="Point-Robot-Sparse", preset="`fast`, latent belief off = VariBAD matched (round 7)", runs=["zen5_r7_latent-off_s*"],
         metric="success", machine=ZEN5_FAST, date="2026-12-24", commit="090dafe", command=POINT_FAST),
    dict(suite="Point-Robot-Sparse", preset="`fast`, HyperX (off-policy, matched; round 8)⁴", runs=["r8_hyperx_fast_s*"],
         metric="success", machine=ZEN5_SLOW, date="2026-12-25", commit="00d0436", command=POINT_BASELINE),
    dict(suite="Point-Robot-Sparse", preset="`fast`, PEARL (shared-SAC, matched; round 8)⁴", runs=["r8_pearl_fast_s*"],
         metric="success", machine=ZEN5_SLOW, date="2026-12-25", commit="775a006", command=POINT_BASELINE),
    dict(suite="Point-Robot-Sparse", preset="`fast`, RL² (recurrent SAC, matched; round 9)⁴", runs=["r9_rl2_fast_s*"],
         metric="success", machine=ZEN5_SLOW, date="2026-12-25", commit="087f8c3", command=POINT_RL2),
    dict(suite="Point-Robot-Sparse", preset="`fast`, MetaCURE (shared-SAC, GRU encoder, matched; round 10)⁴",
         runs=["r10_metacure_fast_s*"], metric="success", machine=ZEN5_SLOW, date="2026-12-25", commit="4622ef1",
         command=POINT_METACURE),
    dict(suite="Point-Robot-Sparse", preset="`reference`, 20 iterations", runs=["zen5_reference_s73"],
         metric="success", machine=ZEN5_FAST, date="2026-12-24", commit="090dafe",
         command="./build/examples/point_robot_sparse --preset reference --seed 73 --iterations 20 --eval-every 5 "
                 "--threads 2 --out results/zen5_reference_s73"),
    dict(suite="Point-Robot-Sparse", preset="`reference`, 200 iterations¹", runs=["reference_full_s73_v2"],
         metric="success", machine=ZEN5_OLD, date="2026-12-18", commit="488d44a",
         command="./build/examples/point_robot_sparse --preset reference --seed 73 --iterations 200 --eval-every 50 "
                 "--threads 2 --checkpoint-every 25 --out results/reference_full_s73_v2"),
    dict(suite="Cheetah-Vel-Sparse", preset="`fast` (round 4)²", runs=["mujoco_cheetah_fast_r4_s*"],
         metric="return", machine=ZEN5_OLD, date="2026-12-16/17", commit="ef132a7",
         command="./build-mujoco/examples/cheetah_vel_sparse --preset fast --seed S --threads 1 "
                 "--velocity-range 3 4 --velocity-range 4 5 --out results/mujoco_cheetah_fast_r4_sS   # S = 1, 2"),
    dict(suite="Cheetah-Vel-Sparse", preset="`reference`, 2 iterations³", runs=["mujoco_cheetah_reference_s73"],
         metric="return", machine=ZEN5_OLD, date="2026-12-16", commit="< c28db9c",
         command="./build-mujoco/examples/cheetah_vel_sparse --preset reference --seed 73 --iterations 2 --eval-every 1 "
                 "--velocity-range 3 4 --velocity-range 4 5 --out results/mujoco_cheetah_reference_s73"),
    dict(suite="Walker-Rand-Params", preset="`fast` (round 4)²", runs=["mujoco_walker_fast_r4_s*"],
         metric="return", machine=ZEN5_OLD, date="2026-12-16/17", commit="ef132a7",
         command="./build-mujoco/examples/walker_rand_params --preset fast --seed S --threads 1 "
                 "--out results/mujoco_walker_fast_r4_sS   # S = 1, 2"),
    dict(suite="Walker-Rand-Params", preset="`reference`, 2 iterations³", runs=["mujoco_walker_reference_2it"],
         metric="return", machine=ZEN5_OLD, date="2026-12-16", commit="c28db9c..0737df6",
         command="./build-mujoco/examples/walker_rand_params --preset reference --seed 73 --iterations 2 --eval-every 1 "
                 "--threads 2 --out results/mujoco_walker_reference_2it"),
    dict(suite="Panda Reach (Bullet)", preset="`fast`", runs=["panda_reach_bullet_fast_s1"],
         metric="success", machine=ZEN5_OLD, date="2026-12-16", commit="ae592a4",
         command="./build-bullet/examples/panda_reach --backend bullet --preset fast --seed 1 --threads 1 "
                 "--out results/panda_reach_bullet_fast_s1"),
    dict(suite="Panda Push (Bullet)", preset="`fast`", runs=["panda_push_bullet_fast_s1"],
         metric="success", machine=ZEN5_OLD, date="2026-12-16", commit="c28db9c..5c5ea81",
         command="./build-bullet/examples/panda_push --preset fast --seed 1 --threads 1 "
                 "--out results/panda_push_bullet_fast_s1"),
    dict(suite="Panda Pick-And-Place (Bullet)", preset="`fast`", runs=["panda_pick_and_place_bullet_fast_s1"],
         metric="success", machine=ZEN5_OLD, date="2026-12-16", commit="ae592a4",
         command="./build-bullet/examples/panda_pick_and_place --preset fast --seed 1 --threads 1 "
                 "--out results/panda_pick_and_place_bullet_fast_s1"),
    dict(suite="Panda Reach (Bullet)", preset="`reference`, 2 iterations³", runs=["panda_reach_bullet_reference_2it"],
         metric="success", machine=ZEN5_OLD, date="2026-12-16", commit="ae592a4",
         command="./build-bullet/examples/panda_reach --backend bullet --preset reference --iterations 2 --eval-every 1 "
                 "--threads 1 --seed 73 --out results/panda_reach_bullet_reference_2it"),
    dict(suite="Panda Push (Bullet)", preset="`reference`, 2 iterations³", runs=["panda_push_bullet_reference_2it"],
         metric="success", machine=ZEN5_OLD, date="2026-12-16", commit="< c28db9c",
         command="./build-bullet/examples/panda_push --preset reference --iterations 2 --eval-every 1 --threads 1 "
                 "--seed 73 --out results/panda_push_bullet_reference_2it"),
    dict(suite="Panda Pick-And-Place (Bullet)", preset="`reference`, 2 iterations³", runs=["panda_pick_and_place_bullet_reference_2it"],
         metric="success", machine=ZEN5_OLD, date="2026-12-16", commit="< c28db9c",
         command="./build-bullet/examples/panda_pick_and_place --preset reference --iterations 2 --eval-every 1 "
                 "--threads 1 --seed 73 --out results/panda_pick_and_place_bullet_reference_2it"),
]

# Runs that are not the default build's answer (printed with --experiments): round 7 without
# contraction, with a CI run beside it on the same cores (its wall times are no budget figures).
EXPERIMENTS = [
    dict(suite="Point-Robot-Sparse", preset="`fast`, SimBelief, no contraction", runs=["zen5_nofc_none_s*"],
         metric="success", machine=ZEN5_FAST, date="2026-12-24", commit="090dafe", command=POINT_NOFC),
    dict(suite="Point-Robot-Sparse", preset="`fast`, latent off, no contraction", runs=["zen5_nofc_latent-off_s*"],
         metric="success", machine=ZEN5_FAST, date="2026-12-24", commit="090dafe", command=POINT_NOFC),
]

LAST_EVALUATIONS = 6


def run_folders(root, patterns):
    folders = []
    for pattern in patterns:
        folders += sorted(os.path.dirname(p) for p in glob.glob(os.path.join(root, pattern, "summary.json")))
    return folders


def load(folder):
    with open(os.path.join(folder, "summary.json")) as f:
        summary = json.load(f)
    with open(os.path.join(folder, "eval.csv"), newline="") as f:
        evals = [row for row in csv.DictReader(f) if row["split"] == "eval"]
    return summary, evals


def spread(values, digits):
    """mean ± sample standard deviation over seeds, as tools/summarize_results.py prints it."""
    if len(values) == 1:
        return "%.*f" % (digits, values[0])
    return "%.*f ± %.*f" % (digits, statistics.mean(values), digits, statistics.stdev(values))


def row(root, entry):
    folders = run_folders(root, entry["runs"])
    if not folders:
        raise FileNotFoundError("no run folder matches %s under %s" % (entry["runs"], root))
    runs = [load(folder) for folder in folders]
    metric = entry["metric"]
    digits = 2 if metric == "success" else 1
    csv_column = "success" if metric == "success" else "return_mean"
    seeds = ", ".join(str(int(s["seed"])) for s, _ in runs)
    final = spread([s["eval_" + metric] for s, _ in runs], digits)
    if all(len(evals) >= LAST_EVALUATIONS for _, evals in runs):
        last = "%.*f" % (digits, statistics.mean(
            statistics.mean(float(r[csv_column]) for r in evals[-LAST_EVALUATIONS:]) for _, evals in runs))
    else:
        last = "–"
    ood_keys = sorted({k for s, _ in runs for k in s.get("ood", {})})
    ood = "; ".join("%s: %s" % (k, spread([s["ood"][k][metric] for s, _ in runs if k in s["ood"]], digits))
                    for k in ood_keys) or "–"
    walls = [s["wall_seconds"] / 60 for s, _ in runs]
    wall = "%.1f (%.1f)" % (statistics.mean(walls), max(walls)) if len(walls) > 1 else "%.1f" % walls[0]
    per_iteration = "%.2f (%.2f)" % (statistics.mean(s["wall_seconds"] / s["iterations"] for s, _ in runs),
                                     statistics.mean(s["seconds_rl_updates"] / s["iterations"] for s, _ in runs))
    name = "eval success" if metric == "success" else "eval return"
    return [entry["suite"], entry["preset"], entry["machine"], entry["date"], entry["commit"], seeds,
            "%d" % runs[0][0]["iterations"], "%s %s" % (name, final), last, ood, wall, per_iteration]


def table(root, entries=CURRENT):
    header = ["#", "suite", "preset", "machine", "date", "commit", "seeds", "iterations", "final evaluation",
              "last 6 evaluations", "OOD (final)", "wall min (max)", "s / iteration (RL updates)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    commands = []  # [numbers, command]; consecutive rows with one command share its line
    for number, entry in enumerate(entries, 1):
        lines.append("| " + " | ".join([str(number)] + row(root, entry)) + " |")
        if commands and commands[-1][1] == entry["command"]:
            commands[-1][0].append(number)
        else:
            commands.append([[number], entry["command"]])
    text = ["%5s: %s" % (",".join(map(str, numbers)), command) for numbers, command in commands]
    return "\n".join(lines) + "\n\n```sh\n" + "\n".join(text) + "\n```"


def main(argv):
    entries = CURRENT
    if "--experiments" in argv:
        argv = [a for a in argv if a != "--experiments"]
        entries = EXPERIMENTS
    root = argv[1] if len(argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "docs", "results")
    try:
        print(table(root, entries))
    except (OSError, KeyError, ValueError) as error:
        print("current_results: %s" % error, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
