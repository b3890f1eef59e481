#!/usr/bin/env python3
"""Plots of SimBelief runs, to PNG and SVG (Debian: python3-matplotlib, python3-sklearn).

  tools/plots.py curves RUN_DIR... [--out PREFIX] [--split eval]
      learning curves over seeds: mean and spread (min-max band, ±1 std line) of the success rate and of
      the return of each episode of the meta-episode, against env steps, from each run's eval.csv.
      Runs are grouped by folder name without its trailing _s<seed>.
  tools/plots.py trajectories DUMP [--tasks 5] [--episodes 2] [--out PREFIX]
      Point-Robot exploration trajectories of the first episodes on the first 5 eval tasks (paper Fig. 5).
  tools/plots.py tsne DUMP [--out PREFIX] [--split eval] [--perplexity 30] [--max-points 1000]
      t-SNE of the specific belief b_r and the latent belief b_l (their means) across tasks (paper Fig. 6).
  tools/plots.py correlation DUMP [--out PREFIX] [--split eval]
      cosine-similarity matrices across tasks of b_r, b_l and the mixture (paper Fig. 9): per task the
      belief means averaged over the last episode, centred over tasks, tasks sorted by goal angle.
  tools/plots.py ood RUN_DIR... [--out PREFIX]
      out-of-distribution bars (paper Fig. 4): the final success in distribution (eval) and on every OOD
      set, mean and standard deviation over seeds (summary.json), one colour per run group.
  tools/plots.py tsne-algorithms DUMP... [--out PREFIX] [--split eval] [--max-points 1000]
      one t-SNE panel per dump of the belief each method's policy is conditioned on (paper Fig. H1):
      the mixture for SimBelief (b_r alone for VariBAD and HyperX), the posterior mean of z for PEARL.
  tools/plots.py all RUN_DIR... --out DIR [--max-points 1000]
      all of the above; the belief plots from the last dump of the first run.

DUMP is a belief dump (docs/workflow.md): a run folder (its last dumps/beliefs_iter*.csv, else an
eval-only beliefs.csv), a folder written by --eval-only, or a CSV file.
"""
import argparse
import csv
import glob
import json
import math
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def save(fig, prefix):
    os.makedirs(os.path.dirname(os.path.abspath(prefix)), exist_ok=True)
    paths = []
    for ext in ("png", "svg"):
        path = "%s.%s" % (prefix, ext)
        fig.savefig(path, dpi=110, bbox_inches="tight")
        paths.append(path)
    plt.close(fig)
    for p in paths:
        print("wrote", p)
    return paths


# ---- learning curves --------------------------------------------------------------------------
def read_eval_csv(path, split):
    rows = [r for r in csv.DictReader(open(path)) if r["split"] == split]
    if not rows:
        return None
    episodes = sorted((k for k in rows[0] if k.startswith("return_ep")), key=lambda k: int(k[9:]))
    data = {"env_steps": np.array([float(r["env_steps"]) for r in rows]),
            "success": np.array([float(r["success"]) for r in rows])}
    for k in episodes:
        data[k] = np.array([float(r[k]) for r in rows])
    return data


def group_runs(run_dirs):
    groups = {}
    for d in run_dirs:
        name = os.path.basename(os.path.normpath(d))
        groups.setdefault(re.sub(r"_s\d+$", "", name), []).append(d)
    return groups


def band(ax, x, ys, label, color):
    """Mean line, ±1 std dashed, min-max band of several runs of equal length."""
    ys = np.array(ys)
    mean = ys.mean(axis=0)
    ax.plot(x, mean, color=color, label="%s (n=%d)" % (label, len(ys)))
    if len(ys) > 1:
        ax.fill_between(x, ys.min(axis=0), ys.max(axis=0), color=color, alpha=0.2, linewidth=0)
        std = ys.std(axis=0, ddof=1)
        ax.plot(x, mean - std, color=color, linestyle=":", linewidth=0.8)
        ax.plot(x, mean + std, color=color, linestyle=":", linewidth=0.8)


def plot_curves(run_dirs, prefix, split="eval"):
    groups = group_runs(run_dirs)
    loaded = {}
    for key, dirs in groups.items():
        runs = [read_eval_csv(os.path.join(d, "eval.csv"), split) for d in dirs]
        runs = [r for r in runs if r is not None]
        if not runs:
            continue
        n = min(len(r["env_steps"]) for r in runs)  # runs of unequal length: the common prefix
        loaded[key] = [{k: v[:n] for k, v in r.items()} for r in runs]
    if not loaded:
        raise SystemExit("plots.py curves: no eval.csv rows of split '%s' in %s" % (split, run_dirs))
    episodes = sorted({k for runs in loaded.values() for k in runs[0] if k.startswith("return_ep")},
                      key=lambda k: int(k[9:]))
    fig, axes = plt.subplots(1, 1 + len(episodes), figsize=(4.2 * (1 + len(episodes)), 3.4), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (key, runs) in enumerate(sorted(loaded.items())):
        c = colors[i % len(colors)]
        x = runs[0]["env_steps"]
        band(axes[0][0], x, [r["success"] for r in runs], key, c)
        for j, k in enumerate(episodes):
            if all(k in r for r in runs):
                band(axes[0][1 + j], x, [r[k] for r in runs], key, c)
    axes[0][0].set_title("%s success" % split)
    axes[0][0].set_ylim(-0.02, 1.02)
    axes[0][0].set_ylabel("fraction of tasks")
    for j, k in enumerate(episodes):
        axes[0][1 + j].set_title("%s return, episode %s" % (split, k[9:]))
    for ax in axes[0]:
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8, loc="lower right")
    fig.suptitle("mean over seeds; band: min-max, dotted: ±1 std", fontsize=9)
    return save(fig, prefix)


# ---- belief dumps -------------------------------------------------------------------------------
def find_dump(path):
    if os.path.isfile(path):
        return path
    dumps = sorted(glob.glob(os.path.join(path, "dumps", "beliefs_iter*.csv")))
    if dumps:
        return dumps[-1]
    if os.path.isfile(os.path.join(path, "beliefs.csv")):
        return os.path.join(path, "beliefs.csv")
    raise SystemExit("plots.py: no belief dump in %s (run with --dump-beliefs or --eval-only)" % path)


class Dump:
    def __init__(self, path):
        self.path = find_dump(path)
        with open(self.path) as f:
            reader = csv.reader(f)
            self.header = next(reader)
            rows = list(reader)
        if not rows:
            raise SystemExit("plots.py: %s has no rows" % self.path)
        col = {name: i for i, name in enumerate(self.header)}
        self.col = col
        self.split = np.array([r[col["split"]] for r in rows])
        self.numeric = {}
        for name, i in col.items():
            if name != "split":
                self.numeric[name] = np.array([float(r[i]) for r in rows])

    def vec(self, prefix):
        names = sorted((n for n in self.header if re.fullmatch(re.escape(prefix) + r"_\d+", n)),
                       key=lambda n: int(n.rsplit("_", 1)[1]))
        return np.stack([self.numeric[n] for n in names], axis=1) if names else None

    def select(self, split):
        return self.split == split

    def tasks(self, mask):
        return list(dict.fromkeys(self.numeric["task_id"][mask].astype(int)))


def goal_angle(dump, mask, task):
    m = mask & (dump.numeric["task_id"] == task)
    goal = dump.vec("task")
    if goal is None or goal.shape[1] < 2:
        return float(task)
    g = goal[m][0]
    return math.atan2(g[1], g[0])


def plot_trajectories(dump_path, prefix, n_tasks=5, n_episodes=2, split="eval", goal_radius=0.3):
    d = Dump(dump_path)
    mask = d.select(split)
    tasks = d.tasks(mask)[:n_tasks]
    if not tasks:
        raise SystemExit("plots.py trajectories: no rows of split '%s' in %s" % (split, d.path))
    # Positions after each step (next_state); older dumps only have the acted-on state, whose step 0
    # of a later episode is the previous episode's end (the reference's B6 boundary).
    state, goal = d.vec("next_state"), d.vec("task")
    if state is None:
        state = d.vec("state")
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.0 * len(tasks), 2.6), squeeze=False)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    for ax, task in zip(axes[0], tasks):
        m = mask & (d.numeric["task_id"] == task)
        theta = np.linspace(0, math.pi, 100)
        radius = float(np.hypot(*goal[m][0][:2])) if goal is not None else 1.0
        ax.plot(radius * np.cos(theta), radius * np.sin(theta), color="0.8", linewidth=1)
        if goal is not None:
            ax.add_patch(plt.Circle(goal[m][0][:2], goal_radius, color="gold", alpha=0.5))
        for e in range(n_episodes):
            me = m & (d.numeric["episode"] == e)
            if not me.any():
                continue
            order = np.argsort(d.numeric["step"][me])
            xy = state[me][order][:, :2]
            if d.vec("next_state") is None and e > 0:
                xy = xy[1:]
            ax.plot(xy[:, 0], xy[:, 1], color=colors[e % len(colors)], linewidth=1.2, label="episode %d" % (e + 1))
            ax.plot(xy[0, 0], xy[0, 1], "o", color=colors[e % len(colors)], markersize=3)
        ax.set_title("task %d" % task, fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-1.6, 1.6)
        ax.set_ylim(-0.6, 1.6)
        ax.tick_params(labelsize=7)
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.suptitle("exploration trajectories (%s tasks, %s; goal region in gold)" % (split, os.path.basename(d.path)),
                 fontsize=9)
    return save(fig, prefix)


def plot_tsne(dump_path, prefix, split="eval", perplexity=30.0, max_points=1000, seed=0):
    from sklearn.manifold import TSNE

    d = Dump(dump_path)
    mask = d.select(split)
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        raise SystemExit("plots.py tsne: no rows of split '%s' in %s" % (split, d.path))
    if len(idx) > max_points:  # evenly spaced steps of every task
        idx = idx[np.linspace(0, len(idx) - 1, max_points).astype(int)]
    angles = {t: goal_angle(d, mask, t) for t in d.tasks(mask)}
    color = np.array([angles[int(t)] for t in d.numeric["task_id"][idx]])
    fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.8))
    for ax, name, title in zip(axes, ("mu_r", "mu_l"), ("b_r (VAE, specific)", "b_l (latent dynamics)")):
        x = d.vec(name)[idx]
        if np.allclose(x, x[0]):
            ax.text(0.5, 0.5, "constant (latent belief off?)", ha="center", transform=ax.transAxes)
            ax.set_title(title)
            continue
        p = min(perplexity, max(2.0, (len(x) - 1) / 3.0))
        emb = TSNE(n_components=2, perplexity=p, init="pca", random_state=seed).fit_transform(x)
        sc = ax.scatter(emb[:, 0], emb[:, 1], c=color, cmap="viridis", s=4)
        ax.set_title("t-SNE of %s" % title, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(sc, ax=axes, label="goal angle (rad)")
    fig.suptitle("%s tasks, every step of the meta-episode (%s)" % (split, os.path.basename(d.path)), fontsize=9)
    return save(fig, prefix)


def task_beliefs(d, mask, name):
    """Per task: the mean of the belief means over the last inner episode (sorted by goal angle)."""
    tasks = sorted(d.tasks(mask), key=lambda t: goal_angle(d, mask, t))
    x = d.vec(name)
    last = d.numeric["episode"][mask].max()
    out = []
    for t in tasks:
        m = mask & (d.numeric["task_id"] == t) & (d.numeric["episode"] == last)
        out.append(x[m].mean(axis=0))
    return tasks, np.array(out)


def cosine(m):
    """Cosine similarity of the rows after removing their mean over tasks (what tasks share)."""
    m = m - m.mean(axis=0, keepdims=True)
    n = np.linalg.norm(m, axis=1, keepdims=True)
    n[n == 0] = 1
    u = m / n
    return u @ u.T


def plot_correlation(dump_path, prefix, split="eval"):
    d = Dump(dump_path)
    mask = d.select(split)
    if not mask.any():
        raise SystemExit("plots.py correlation: no rows of split '%s' in %s" % (split, d.path))
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    for ax, name, title in zip(axes, ("mu_r", "mu_l", "mu_mix"), ("b_r", "b_l", "mixture")):
        tasks, b = task_beliefs(d, mask, name)
        im = ax.imshow(cosine(b), vmin=-1, vmax=1, cmap="RdBu_r")
        ax.set_title("cosine similarity of centred %s" % title, fontsize=9)
        ax.set_xlabel("task (by goal angle)")
        ax.set_ylabel("task (by goal angle)")
        ax.set_xticks(range(len(tasks)))
        ax.set_xticklabels(tasks, fontsize=5, rotation=90)
        ax.set_yticks(range(len(tasks)))
        ax.set_yticklabels(tasks, fontsize=5)
    fig.colorbar(im, ax=axes)
    fig.suptitle("belief means averaged over the last episode, %s tasks (%s)" % (split, os.path.basename(d.path)),
                 fontsize=9)
    return save(fig, prefix)


def read_summary(run_dir):
    with open(os.path.join(run_dir, "summary.json")) as f:
        return json.load(f)


def plot_ood(run_dirs, prefix):
    groups = group_runs(run_dirs)
    summaries = {k: [read_summary(d) for d in dirs if os.path.isfile(os.path.join(d, "summary.json"))]
                 for k, dirs in groups.items()}
    summaries = {k: v for k, v in summaries.items() if v}
    if not summaries:
        raise SystemExit("plots.py ood: no summary.json in %s" % run_dirs)
    sets = sorted({k for ss in summaries.values() for s in ss for k in s.get("ood", {})}, key=float)
    labels = ["eval (in distribution)"] + ["OOD %s" % k for k in sets]
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(labels) * max(1, len(summaries)) / 2, 3.4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    width = 0.8 / len(summaries)
    for i, (key, ss) in enumerate(sorted(summaries.items())):
        values = [[s["eval_success"] for s in ss]] + [[s["ood"][k]["success"] for s in ss if k in s.get("ood", {})]
                                                       for k in sets]
        means = [np.mean(v) if v else np.nan for v in values]
        stds = [np.std(v, ddof=1) if len(v) > 1 else 0.0 for v in values]
        x = np.arange(len(labels)) + (i - (len(summaries) - 1) / 2) * width
        ax.bar(x, means, width, yerr=stds, capsize=2, color=colors[i % len(colors)], label="%s (n=%d)" % (key, len(ss)))
    ax.set_xticks(np.arange(len(labels)))
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("final success")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("final evaluation; bars: mean over seeds, whiskers: ±1 std", fontsize=9)
    return save(fig, prefix)


def policy_belief(d):
    """The belief means the policy is conditioned on, and their name."""
    x = d.vec("mu_mix")
    if x is not None:
        latent = d.vec("mu_l")
        off = latent is not None and not latent.any()
        return x, "b_r (latent belief off)" if off else "mixture of b_r and b_l"
    x = d.vec("mu_z")
    if x is not None:
        return x, "posterior mean of z (one sample per episode)"
    x = d.vec("h")
    if x is not None:
        return x, "the actor's recurrent state h"
    raise SystemExit("plots.py: %s has no belief columns" % d.path)


def dump_label(d):
    run = os.path.dirname(os.path.dirname(os.path.abspath(d.path)))
    try:
        s = read_summary(run)
        return "%s (%s)" % (s.get("algorithm", "simbelief"), s.get("variant", "sac"))
    except OSError:
        return os.path.basename(run)


def plot_tsne_algorithms(dump_paths, prefix, split="eval", perplexity=30.0, max_points=1000, seed=0):
    from sklearn.manifold import TSNE

    fig, axes = plt.subplots(1, len(dump_paths), figsize=(4.2 * len(dump_paths), 3.8), squeeze=False)
    sc = None
    for ax, path in zip(axes[0], dump_paths):
        d = Dump(path)
        mask = d.select(split)
        idx = np.flatnonzero(mask)
        if len(idx) == 0:
            raise SystemExit("plots.py tsne-algorithms: no rows of split '%s' in %s" % (split, d.path))
        if len(idx) > max_points:
            idx = idx[np.linspace(0, len(idx) - 1, max_points).astype(int)]
        angles = {t: goal_angle(d, mask, t) for t in d.tasks(mask)}
        color = np.array([angles[int(t)] for t in d.numeric["task_id"][idx]])
        x, title = policy_belief(d)
        if "metacure" in dump_label(d):  # the belief follows every exploring step, then holds
            title = "belief mean (every step exploring, then fixed)"
        x = x[idx]
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title("%s\n%s" % (dump_label(d), title), fontsize=8)
        if np.allclose(x, x[0]):
            ax.text(0.5, 0.5, "constant", ha="center", transform=ax.transAxes)
            continue
        p = min(perplexity, max(2.0, (len(x) - 1) / 3.0))
        emb = TSNE(n_components=2, perplexity=p, init="pca", random_state=seed).fit_transform(x)
        sc = ax.scatter(emb[:, 0], emb[:, 1], c=color, cmap="viridis", s=4)
    if sc is not None:
        fig.colorbar(sc, ax=axes, label="goal angle (rad)")
    fig.suptitle("t-SNE of the policy's task belief, %s tasks, every step" % split, fontsize=9, y=1.04)
    return save(fig, prefix)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("curves")
    c.add_argument("runs", nargs="+")
    c.add_argument("--out", default="curves")
    c.add_argument("--split", default="eval")
    for name in ("trajectories", "tsne", "correlation"):
        s = sub.add_parser(name)
        s.add_argument("dump")
        s.add_argument("--out", default=name)
        s.add_argument("--split", default="eval")
        if name == "trajectories":
            s.add_argument("--tasks", type=int, default=5)
            s.add_argument("--episodes", type=int, default=2)
        if name == "tsne":
            s.add_argument("--perplexity", type=float, default=30.0)
            s.add_argument("--max-points", type=int, default=1000, help="rows embedded (evenly spaced)")
    o = sub.add_parser("ood")
    o.add_argument("runs", nargs="+")
    o.add_argument("--out", default="ood")
    t = sub.add_parser("tsne-algorithms")
    t.add_argument("dumps", nargs="+")
    t.add_argument("--out", default="tsne_algorithms")
    t.add_argument("--split", default="eval")
    t.add_argument("--perplexity", type=float, default=30.0)
    t.add_argument("--max-points", type=int, default=1000)
    a = sub.add_parser("all")
    a.add_argument("runs", nargs="+")
    a.add_argument("--out", required=True)
    a.add_argument("--max-points", type=int, default=1000, help="t-SNE rows (evenly spaced)")
    args = p.parse_args(argv)
    if args.cmd == "curves":
        plot_curves(args.runs, args.out, args.split)
    elif args.cmd == "trajectories":
        plot_trajectories(args.dump, args.out, args.tasks, args.episodes, args.split)
    elif args.cmd == "tsne":
        plot_tsne(args.dump, args.out, args.split, args.perplexity, args.max_points)
    elif args.cmd == "correlation":
        plot_correlation(args.dump, args.out, args.split)
    elif args.cmd == "ood":
        plot_ood(args.runs, args.out)
    elif args.cmd == "tsne-algorithms":
        plot_tsne_algorithms(args.dumps, args.out, args.split, args.perplexity, args.max_points)
    else:
        plot_curves(args.runs, os.path.join(args.out, "curves"))
        plot_trajectories(args.runs[0], os.path.join(args.out, "trajectories"))
        plot_tsne(args.runs[0], os.path.join(args.out, "tsne"), max_points=args.max_points)
        plot_correlation(args.runs[0], os.path.join(args.out, "correlation"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
