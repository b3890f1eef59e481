#!/usr/bin/python3
"""PyTorch speed peer for simbelief's C++ benchmark ``bench_sac_update``.

Times one SAC update (critic step + Polyak update + actor step) on a fixed,
pre-generated random batch, so no replay sampling is timed.  The C++ side
(BM_SACUpdatePoint/<rows>, BM_SACUpdateCheetah/<rows>) does the same.

One update (docs/algorithm.md §1.9, §1.10, §3.6, §4):
  critic:  a' ~ pi(x') (no grad), y = r + (1-d) * gamma * (min(Q1',Q2')(x',a') - alpha*logp')
           L_Q = MSE(Q1(x,a), y) + MSE(Q2(x,a), y); backward; clamp grads to [-18, 18];
           one Adam step over both critics (lr 3e-4)
  polyak:  theta' <- (1 - tau) theta' + tau theta, tau = 0.005
  actor:   a~ ~ pi(x) (reparameterised); L_pi = mean(alpha*logp - min(Q1,Q2)(x, a~));
           backward; clamp policy grads to [-18, 18]; Adam (lr 3e-4)
gamma = 0.99, alpha = 0.2 (fixed).

Run with Debian's interpreter: /usr/bin/python3 (it has python3-torch).
Example:
  /usr/bin/python3 bench/compare/torch_sac_update.py --config point,cheetah --rows 256,4096 --json
  env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE /usr/bin/python3 bench/compare/torch_sac_update.py
"""

import argparse
import json
import os
import statistics
import sys
import time

CONFIGS = {
    # name: (policy input dim, hidden layers, action dim)
    "point": (23, [128, 128], 2),
    "cheetah": (41, [128, 128, 128], 6),
}

GAMMA = 0.99
ALPHA = 0.2
TAU = 0.005
LR = 3e-4
CLIP = 18.0
LOG_STD_MIN = -20.0
LOG_STD_MAX = 2.0


def parse_list(values, cast=str):
    out = []
    for v in values:
        for part in str(v).split(","):
            part = part.strip()
            if part:
                out.append(cast(part))
    return out


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--config", action="append", default=None,
                   help="point|cheetah; may be repeated or a comma list (default: both)")
    p.add_argument("--rows", action="append", default=None,
                   help="batch rows, comma list or repeated (default: 256,4096)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seconds", type=float, default=1.0, help="seconds per repetition")
    p.add_argument("--repetitions", type=int, default=5)
    p.add_argument("--warmup", type=int, default=50, help="warm-up updates before timing")
    p.add_argument("--freeze-q", action="store_true",
                   help="critics' requires_grad off during the actor step")
    p.add_argument("--polyak", choices=["foreach", "loop"], default="foreach",
                   help="Polyak implementation (foreach measured faster here)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON object per line")
    a = p.parse_args(argv)
    a.config = parse_list(a.config or ["point,cheetah"])
    for c in a.config:
        if c not in CONFIGS:
            p.error("unknown --config %r (choose from %s)" % (c, ", ".join(CONFIGS)))
    a.rows = parse_list(a.rows or ["256,4096"], int)
    if a.threads < 1:
        p.error("--threads must be >= 1")
    return a


ARGS = parse_args()
# Thread counts must be in the environment before torch (and its BLAS) loads.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = str(ARGS.threads)

try:
    import torch
    import torch.nn as nn
except ImportError as e:  # pragma: no cover
    print("PyTorch peer skipped: cannot import torch with %s (%s); "
          "apt-get install python3-torch libopenblas0-pthread" % (sys.executable, e),
          file=sys.stderr)
    sys.exit(3)

torch.set_num_threads(ARGS.threads)


# --------------------------------------------------------------------------- networks

def mlp(sizes, last_init=None):
    layers = []
    for i in range(len(sizes) - 1):
        lin = nn.Linear(sizes[i], sizes[i + 1])
        layers.append(lin)
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    if last_init is not None:
        with torch.no_grad():
            layers[-1].weight.uniform_(-last_init, last_init)
            layers[-1].bias.uniform_(-last_init, last_init)
    return nn.Sequential(*layers)


class Policy(nn.Module):
    """Tanh-Gaussian policy: MLP with ReLU, final Linear to 2*A = (mean, log_std)."""

    def __init__(self, obs_dim, hidden, act_dim):
        super().__init__()
        self.act_dim = act_dim
        self.net = mlp([obs_dim] + hidden + [2 * act_dim], last_init=1e-3)

    def sample(self, x):
        out = self.net(x)
        mean, log_std = out.split(self.act_dim, dim=1)
        log_std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
        std = log_std.exp()
        eps = torch.randn_like(mean)
        u = mean + std * eps
        a = torch.tanh(u)
        # log N(u; mean, std) with (u - mean) / std == eps exactly (same function of
        # mean, log_std and eps, hence identical value and gradients), minus the
        # tanh correction log(1 - tanh(u)^2 + 1e-6).
        logp = (-0.5 * eps.pow(2) - log_std - 0.9189385332046727
                - torch.log(1.0 - a.pow(2) + 1e-6)).sum(dim=1, keepdim=True)
        return a, logp


def q_forward(q, x, a):
    return q(torch.cat([x, a], dim=1))


# --------------------------------------------------------------------------- one update

class SAC:
    def __init__(self, obs_dim, hidden, act_dim, freeze_q, polyak):
        import copy
        self.policy = Policy(obs_dim, hidden, act_dim)
        self.q1 = mlp([obs_dim + act_dim] + hidden + [1], last_init=3e-3)
        self.q2 = mlp([obs_dim + act_dim] + hidden + [1], last_init=3e-3)
        self.q1_t = copy.deepcopy(self.q1)
        self.q2_t = copy.deepcopy(self.q2)
        for p in list(self.q1_t.parameters()) + list(self.q2_t.parameters()):
            p.requires_grad_(False)
        self.q_params = list(self.q1.parameters()) + list(self.q2.parameters())
        self.qt_params = list(self.q1_t.parameters()) + list(self.q2_t.parameters())
        self.pi_params = list(self.policy.parameters())
        self.q_opt = torch.optim.Adam(self.q_params, lr=LR)
        self.pi_opt = torch.optim.Adam(self.pi_params, lr=LR)
        self.freeze_q = freeze_q
        self.polyak = self.polyak_foreach if polyak == "foreach" else self.polyak_loop

    @torch.no_grad()
    def polyak_foreach(self):
        torch._foreach_mul_(self.qt_params, 1.0 - TAU)
        torch._foreach_add_(self.qt_params, self.q_params, alpha=TAU)

    @torch.no_grad()
    def polyak_loop(self):
        for pt, p in zip(self.qt_params, self.q_params):
            pt.mul_(1.0 - TAU).add_(p, alpha=TAU)

    def update(self, x, a, r, x2, d):
        # ---- critic step
        with torch.no_grad():
            a2, logp2 = self.policy.sample(x2)
            xa2 = torch.cat([x2, a2], dim=1)
            q_next = torch.min(self.q1_t(xa2), self.q2_t(xa2)) - ALPHA * logp2
            y = r + (1.0 - d) * GAMMA * q_next
        xa = torch.cat([x, a], dim=1)
        q1 = self.q1(xa)
        q2 = self.q2(xa)
        loss_q = nn.functional.mse_loss(q1, y) + nn.functional.mse_loss(q2, y)
        self.q_opt.zero_grad(set_to_none=True)
        loss_q.backward()
        nn.utils.clip_grad_value_(self.q_params, CLIP)
        self.q_opt.step()
        # ---- target critics
        self.polyak()
        # ---- actor step
        if self.freeze_q:
            for p in self.q_params:
                p.requires_grad_(False)
        at, logp = self.policy.sample(x)
        xat = torch.cat([x, at], dim=1)
        q_pi = torch.min(self.q1(xat), self.q2(xat))
        loss_pi = (ALPHA * logp - q_pi).mean()
        self.pi_opt.zero_grad(set_to_none=True)
        loss_pi.backward()
        nn.utils.clip_grad_value_(self.pi_params, CLIP)
        self.pi_opt.step()
        if self.freeze_q:
            for p in self.q_params:
                p.requires_grad_(True)
        # Without --freeze-q the actor backward also accumulated critic weight
        # gradients; they are discarded by the next critic zero_grad, as in the reference.


# --------------------------------------------------------------------------- BLAS info

def blas_info():
    # Make sure a GEMM has run so that the BLAS library is loaded and initialised.
    m = torch.randn(64, 64)
    (m @ m).sum().item()
    libs = []
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                parts = line.split()
                if len(parts) >= 6:
                    path = parts[-1]
                    base = os.path.basename(path)
                    if any(k in base for k in ("libblas", "libopenblas", "libmkl", "libcblas",
                                               "libblis", "libatlas")):
                        if path not in libs:
                            libs.append(path)
    except OSError:
        pass
    resolved = [os.path.realpath(p) for p in libs]
    corename = None
    openblas_config = None
    try:
        import ctypes
        for p in libs:
            if "openblas" in p:
                lib = ctypes.CDLL(p)
                lib.openblas_get_corename.restype = ctypes.c_char_p
                lib.openblas_get_config.restype = ctypes.c_char_p
                corename = lib.openblas_get_corename().decode()
                openblas_config = lib.openblas_get_config().decode().strip()
                break
    except (OSError, AttributeError):
        pass
    cfg = torch.__config__.show()
    import re
    cfg_blas = re.findall(r"\b((?:BLAS|LAPACK)_INFO=[^,\s]*)", cfg)
    if "openblas" in " ".join(resolved).lower():
        kind = "openblas"
    elif any("/blas/" in p for p in resolved):
        kind = "reference"
    elif any("mkl" in p for p in resolved):
        kind = "mkl"
    else:
        kind = "unknown"
    return {
        "blas": kind,
        "blas_libs": libs,
        "blas_libs_resolved": resolved,
        "openblas_corename": corename,
        "openblas_config": openblas_config,
        "torch_config_blas": cfg_blas,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "OPENBLAS_L2_SIZE": os.environ.get("OPENBLAS_L2_SIZE"),
    }


# --------------------------------------------------------------------------- timing

def bench_one(config, rows, args):
    obs_dim, hidden, act_dim = CONFIGS[config]
    torch.manual_seed(args.seed)
    sac = SAC(obs_dim, hidden, act_dim, args.freeze_q, args.polyak)
    x = torch.randn(rows, obs_dim)
    a = torch.rand(rows, act_dim) * 2.0 - 1.0
    r = torch.randn(rows, 1)
    x2 = torch.randn(rows, obs_dim)
    d = torch.zeros(rows, 1)
    for _ in range(args.warmup):
        sac.update(x, a, r, x2, d)
    per_rep = []
    counts = []
    for _ in range(args.repetitions):
        n = 0
        t0 = time.perf_counter()
        while True:
            sac.update(x, a, r, x2, d)
            n += 1
            el = time.perf_counter() - t0
            if el >= args.seconds:
                break
        per_rep.append(el * 1e3 / n)
        counts.append(n)
    return {
        "config": config,
        "rows": rows,
        "obs_dim": obs_dim,
        "hidden": hidden,
        "act_dim": act_dim,
        "threads": args.threads,
        "freeze_q": bool(args.freeze_q),
        "polyak": args.polyak,
        "median_ms": statistics.median(per_rep),
        "min_ms": min(per_rep),
        "max_ms": max(per_rep),
        "rep_ms": per_rep,
        "updates_per_rep": counts,
        "updates_per_s": 1e3 / statistics.median(per_rep),
    }


def main(args):
    info = blas_info()
    info.update({"torch": torch.__version__, "python": sys.executable,
                 "torch_threads": torch.get_num_threads()})
    if not args.json:
        print("# torch %s, %s, threads=%d, blas=%s corename=%s OPENBLAS_CORETYPE=%s"
              % (info["torch"], sys.executable, info["torch_threads"], info["blas"],
                 info["openblas_corename"], info["OPENBLAS_CORETYPE"]))
        print("# blas libs: %s" % ", ".join(info["blas_libs_resolved"]))
        for l in info["torch_config_blas"]:
            print("# torch config: %s" % l)
        print("# %-8s %6s %9s %11s %9s %9s %9s" % ("config", "rows", "freeze_q",
                                                   "median_ms", "min_ms", "max_ms", "upd/s"))
    for config in args.config:
        for rows in args.rows:
            res = bench_one(config, rows, args)
            if args.json:
                res.update(info)
                print(json.dumps(res), flush=True)
            else:
                print("  %-8s %6d %9s %11.3f %9.3f %9.3f %9.1f"
                      % (config, rows, res["freeze_q"], res["median_ms"], res["min_ms"],
                         res["max_ms"], res["updates_per_s"]), flush=True)


if __name__ == "__main__":
    main(ARGS)
