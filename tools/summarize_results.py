#!/usr/bin/env python3
"""Summarise example runs: mean and spread over seeds of the last evaluation of each run.

Usage: tools/summarize_results.py RESULTS_DIR [PATTERN ...]
Each run folder holds summary.json (written by the examples). Runs are grouped by the folder name
with its trailing `_s<seed>` removed. Prints a Markdown table (mean ± sample standard deviation over
seeds); exits 1 when no run matched. tools/sweep imports table().
"last 5" is each run's mean eval success over its last five evaluations (eval.csv), then the mean
and spread of that over seeds: a final evaluation of 20 tasks moves by about ±0.1 from one
evaluation to the next. "algorithm" is summary.json's algorithm and variant.
"""
import csv
import glob
import json
import os
import re
import statistics
import sys


def last_five_success(run_dir):
    """The mean eval success over a run's last five evaluations, or None without eval.csv rows."""
    path = os.path.join(run_dir, "eval.csv")
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        values = [float(r["success"]) for r in csv.DictReader(f) if r.get("split") == "eval"]
    return statistics.mean(values[-5:]) if values else None


def table(root, patterns=("*",)):
    """The Markdown table of the runs under `root` whose folder names match `patterns`."""
    groups = {}
    for pattern in patterns:
        for path in sorted(glob.glob(os.path.join(root, pattern, "summary.json"))):
            run = os.path.basename(os.path.dirname(path))
            with open(path) as f:
                s = json.load(f)
            key = re.sub(r"_s\d+$", "", run)
            s["_last5"] = last_five_success(os.path.dirname(path))
            groups.setdefault(key, []).append((run, s))
    def ms(values):
        if not values:
            return "n/a"
        if len(values) == 1:
            return "%.2f" % values[0]
        return "%.2f ± %.2f" % (statistics.mean(values), statistics.stdev(values))
    ood_keys = sorted({k for runs in groups.values() for _, s in runs for k in s.get("ood", {})})
    header = ["runs", "seeds", "iterations", "env steps", "eval success", "eval success (last 5)", "eval return",
              "train success"]
    header += ["OOD r=%s success" % k for k in ood_keys] + ["wall min (max)", "algorithm"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for key, runs in groups.items():
        ss = [s for _, s in runs]
        row = [key, ",".join(str(int(s["seed"])) for s in ss), "%d" % ss[0]["iterations"], "%d" % ss[0]["env_steps"],
               ms([s["eval_success"] for s in ss]), ms([s["_last5"] for s in ss if s["_last5"] is not None]),
               ms([s["eval_return"] for s in ss]), ms([s["train_success"] for s in ss])]
        row += [ms([s["ood"][k]["success"] for s in ss if k in s.get("ood", {})]) for k in ood_keys]
        walls = [s["wall_seconds"] / 60 for s in ss]
        row.append("%.1f (%.1f)" % (statistics.mean(walls), max(walls)))
        row.append(", ".join(sorted({"%s (%s)" % (s.get("algorithm", "simbelief"), s.get("variant", "sac")) for s in ss})))
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines), sum(len(r) for r in groups.values())


def main():
    if len(sys.argv) < 2:
        print(__doc__)
        return 2
    text, count = table(sys.argv[1], sys.argv[2:] or ["*"])
    print(text)
    return 0 if count else 1


if __name__ == "__main__":
    sys.exit(main())
