#!/usr/bin/env python3
"""Fingerprint of a run's numbers: an MD5 that two runs share exactly when they computed the same bits.

Usage: tools/fingerprint.py RUN_DIR [RUN_DIR ...]
Prints one line per run: "<md5>  <RUN_DIR>". The digest covers metrics.jsonl (every training
statistic of every iteration) and eval.csv (every evaluation), with the fields that measure the
machine rather than the computation left out: keys containing "seconds", "rss" or "wall" in
metrics.jsonl, the wall_seconds column of eval.csv. JSON lines are re-written canonically (sorted
keys, no spaces; Python's float repr is exact), so the digest does not depend on the writer's layout.
Use it to compare builds, flags or machines (docs/fidelity.md): equal digests mean equal results.
Exits 1 when a run folder lacks either file or a line is not valid JSON.
"""
import csv
import hashlib
import json
import os
import sys

MACHINE_FIELDS = ("seconds", "rss", "wall")


def fingerprint(run_dir):
    digest = hashlib.md5()
    with open(os.path.join(run_dir, "metrics.jsonl")) as f:
        for number, line in enumerate(f, 1):
            try:
                record = json.loads(line)
            except json.JSONDecodeError as error:
                raise ValueError("%s/metrics.jsonl line %d: %s" % (run_dir, number, error)) from None
            record = {k: v for k, v in record.items() if not any(m in k for m in MACHINE_FIELDS)}
            digest.update(json.dumps(record, sort_keys=True, separators=(",", ":")).encode() + b"\n")
    digest.update(b"eval.csv\n")
    with open(os.path.join(run_dir, "eval.csv"), newline="") as f:
        rows = list(csv.reader(f))
    keep = [i for i, name in enumerate(rows[0] if rows else []) if name != "wall_seconds"]
    for row in rows:
        digest.update((",".join(row[i] for i in keep if i < len(row)) + "\n").encode())
    return digest.hexdigest()


def main(argv):
    if len(argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    status = 0
    for run_dir in argv[1:]:
        try:
            print("%s  %s" % (fingerprint(run_dir), run_dir))
        except (OSError, ValueError) as error:
            print("fingerprint: %s" % error, file=sys.stderr)
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv))
