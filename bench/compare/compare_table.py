#!/usr/bin/env python3
"""Summarise a run_compare.sh output directory (standard library only).

Files read from OUTDIR:
  cpp_<i>.json            Google Benchmark JSON (--benchmark_format=json), one per repeat
  py_<variant>_<i>.jsonl  torch_sac_update.py --json output, one per repeat and variant

Prints: config, rows, C++ ms (median over repeats), PyTorch ms per variant
(median over repeats of each process's median) and the ratio PyTorch / C++.
"""

import glob
import json
import os
import re
import statistics
import sys

UNIT_TO_MS = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}
NAME_RE = re.compile(r"^BM_SACUpdate(Point|Cheetah)/(\d+)(?:/real_time)?$")

# Known variants in display order, with a short column heading.
VARIANTS = [
    ("env", "torch env"),
    ("auto", "torch auto"),
    ("env_freeze", "torch env fq"),
    ("auto_freeze", "torch auto fq"),
]
VARIANT_HELP = {
    "env": "PyTorch with the machine's environment as is (OPENBLAS_CORETYPE as set)",
    "auto": "PyTorch under env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE (OpenBLAS auto-detects its kernels)",
    "env_freeze": "as 'env', with --freeze-q",
    "auto_freeze": "as 'auto', with --freeze-q",
}


def read_cpp(path):
    """Return {(config, rows): ms} from one Google Benchmark JSON file."""
    with open(path) as f:
        data = json.load(f)
    per = {}
    aggregates = {}
    for b in data.get("benchmarks", []):
        run_name = b.get("run_name", b.get("name", ""))
        if b.get("error_occurred"):
            continue
        m = NAME_RE.match(run_name)
        if not m:
            continue
        key = (m.group(1).lower(), int(m.group(2)))
        ms = float(b["real_time"]) * UNIT_TO_MS.get(b.get("time_unit", "ns"), 1e-6)
        if b.get("run_type") == "aggregate":
            aggregates.setdefault(key, {})[b.get("aggregate_name", "")] = ms
        else:
            per.setdefault(key, []).append(ms)
    out = {}
    for key in set(per) | set(aggregates):
        agg = aggregates.get(key, {})
        if "median" in agg:
            out[key] = agg["median"]
        elif key in per:
            out[key] = statistics.median(per[key])
        elif "mean" in agg:
            out[key] = agg["mean"]
    return out, data.get("context", {})


def read_py(path):
    out = {}
    info = None
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line.startswith("{"):
                continue
            r = json.loads(line)
            out[(r["config"], int(r["rows"]))] = (float(r["median_ms"]), float(r["min_ms"]))
            info = r
    return out, info


def fmt(v, spec="%.3f"):
    return "-" if v is None else spec % v


def main(argv):
    if len(argv) != 2:
        print("usage: compare_table.py OUTDIR", file=sys.stderr)
        return 2
    outdir = argv[1]
    cpp = {}
    cpp_ctx = None
    for p in sorted(glob.glob(os.path.join(outdir, "cpp_*.json"))):
        try:
            res, ctx = read_cpp(p)
        except (OSError, ValueError, KeyError) as e:
            print("warning: cannot parse %s: %s" % (p, e), file=sys.stderr)
            continue
        cpp_ctx = cpp_ctx or ctx
        for k, v in res.items():
            cpp.setdefault(k, []).append(v)

    py = {}
    py_min = {}
    py_info = {}
    variants_seen = set()
    for p in sorted(glob.glob(os.path.join(outdir, "py_*_*.jsonl"))):
        m = re.match(r"^py_(.+)_(\d+)\.jsonl$", os.path.basename(p))
        if not m:
            continue
        var = m.group(1)
        try:
            res, info = read_py(p)
        except (OSError, ValueError, KeyError) as e:
            print("warning: cannot parse %s: %s" % (p, e), file=sys.stderr)
            continue
        if not res:
            continue
        variants_seen.add(var)
        if info is not None:
            py_info.setdefault(var, info)
        for k, (med, mn) in res.items():
            py.setdefault((var, k), []).append(med)
            py_min.setdefault((var, k), []).append(mn)

    variants = [(v, h) for v, h in VARIANTS if v in variants_seen]
    variants += [(v, "torch " + v) for v in sorted(variants_seen) if v not in dict(VARIANTS)]

    keys = sorted(set(cpp) | {k for (_, k) in py},
                  key=lambda k: (["point", "cheetah"].index(k[0]) if k[0] in ("point", "cheetah")
                                 else 9, k[0], k[1]))
    if not keys:
        print("no results found in %s" % outdir)
        return 1

    n_cpp = max((len(v) for v in cpp.values()), default=0)
    print()
    print("SAC update, ms per update (median over %d C++ process(es); PyTorch: median over processes"
          " of each process's median); ratio = PyTorch / C++ (> 1: C++ faster)" % n_cpp)
    if cpp_ctx:
        print("C++ context: %s, %s CPUs @ %s MHz, library build %s"
              % (cpp_ctx.get("executable", "?"), cpp_ctx.get("num_cpus", "?"),
                 cpp_ctx.get("mhz_per_cpu", "?"), cpp_ctx.get("library_build_type", "?")))
    for v, h in variants:
        inf = py_info.get(v, {})
        print("%-14s = %s; blas=%s, OpenBLAS kernels=%s, OPENBLAS_CORETYPE=%s"
              % (h, VARIANT_HELP.get(v, v), inf.get("blas"), inf.get("openblas_corename"),
                 inf.get("OPENBLAS_CORETYPE")))
    head = "%-8s %5s %10s" % ("config", "rows", "C++ ms")
    for v, h in variants:
        head += " %14s %7s" % (h, "ratio")
    print()
    print(head)
    print("-" * len(head))
    for k in keys:
        c = statistics.median(cpp[k]) if k in cpp else None
        line = "%-8s %5d %10s" % (k[0], k[1], fmt(c))
        for v, _ in variants:
            vals = py.get((v, k))
            p = statistics.median(vals) if vals else None
            ratio = p / c if (p is not None and c) else None
            line += " %14s %7s" % (fmt(p), fmt(ratio, "%.2fx"))
        print(line)
    # Best repetition: less sensitive to other processes on a busy machine.
    if variants:
        print()
        print("PyTorch best repetition (min over processes of min_ms), ms per update:")
        print("%-8s %5s" % ("config", "rows") + "".join(" %14s" % h for _, h in variants))
        for k in keys:
            line = "%-8s %5d" % (k[0], k[1])
            for v, _ in variants:
                vals = py_min.get((v, k))
                line += " %14s" % fmt(min(vals) if vals else None)
            print(line)
    # Spread, for reading the medians with their noise.
    print()
    for k in keys:
        parts = []
        if k in cpp:
            parts.append("C++ %s" % "/".join("%.3f" % x for x in cpp[k]))
        for v, h in variants:
            vals = py.get((v, k))
            if vals:
                parts.append("%s %s" % (h, "/".join("%.3f" % x for x in vals)))
        print("  per process %s/%d: %s" % (k[0], k[1], "; ".join(parts)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
