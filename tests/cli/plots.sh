#!/usr/bin/env bash
# Plots from saved runs: a tiny training of two seeds with belief dumps (and one of PEARL), then every
# plot of tools/plots.py (learning curves over seeds, trajectories, t-SNE, cosine matrices, OOD bars,
# the t-SNE of each algorithm's belief) as PNG and SVG;
# asserts that each image exists, is a real image of a sensible size and is not trivially small.
# Usage: plots.sh EXAMPLE_BINARY   (needs python3 with matplotlib and scikit-learn)
set -euo pipefail
bin="$1"
root="$(cd "$(dirname "$0")/../.." && pwd)"
py=""
for candidate in python3 /usr/bin/python3; do
  if "$candidate" -c "import matplotlib, sklearn" 2>/dev/null; then py="$candidate"; break; fi
done
[ -n "$py" ] || { echo "FAIL: no python3 with matplotlib and scikit-learn (apt-get install python3-matplotlib python3-sklearn)"; exit 1; }
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
for seed in 1 2; do
  "$bin" --seed "$seed" --iterations 3 --eval-every 1 --rl-updates 10 --vae-updates 2 --threads 1 \
      --dump-beliefs --ood-radius 1.2 --out "$dir/tiny_s$seed" > "$dir/tiny_s$seed.log"
done
[ "$(ls "$dir/tiny_s1/dumps" | wc -l)" -eq 3 ] || { echo "FAIL: expected one dump per evaluation"; exit 1; }
"$bin" --algorithm pearl --seed 1 --iterations 2 --eval-every 2 --rl-updates 5 --threads 1 --dump-beliefs \
    --ood-radius 1.2 --out "$dir/pearl_s1" > "$dir/pearl_s1.log"
head -1 "$dir/pearl_s1/dumps/beliefs_iter000002.csv" | grep -q ",mu_z_0," || { echo "FAIL: PEARL dump without mu_z columns"; exit 1; }
"$bin" --algorithm rl2 --seed 1 --iterations 2 --eval-every 2 --rl-updates 2 --threads 1 --dump-beliefs \
    --ood-radius 1.2 --out "$dir/rl2_s1" > "$dir/rl2_s1.log"
"$bin" --algorithm metacure --seed 1 --iterations 2 --eval-every 2 --rl-updates 2 --threads 1 --dump-beliefs \
    --ood-radius 1.2 --out "$dir/metacure_s1" > "$dir/metacure_s1.log"
"$py" "$root/tools/plots.py" all "$dir/tiny_s1" "$dir/tiny_s2" --out "$dir/img" --max-points 300
"$py" "$root/tools/plots.py" ood "$dir/tiny_s1" "$dir/tiny_s2" "$dir/pearl_s1" "$dir/rl2_s1" "$dir/metacure_s1" --out "$dir/img/ood"
"$py" "$root/tools/plots.py" tsne-algorithms "$dir/tiny_s1" "$dir/pearl_s1" "$dir/rl2_s1/dumps/beliefs_iter000002.csv" "$dir/metacure_s1" \
    --max-points 300 --out "$dir/img/tsne_algorithms"
# The OOD split and an explicit dump file work too.
"$py" "$root/tools/plots.py" correlation "$dir/tiny_s1/dumps/beliefs_iter000002.csv" --split ood-1.2 --out "$dir/img/ood_correlation"
"$py" - "$dir/img" <<'PYEOF'
import os, struct, sys
d = sys.argv[1]
bad = 0
for name in ("curves", "trajectories", "tsne", "correlation", "ood_correlation", "ood", "tsne_algorithms"):
    png, svg = os.path.join(d, name + ".png"), os.path.join(d, name + ".svg")
    ok = os.path.isfile(png) and os.path.isfile(svg)
    if ok:
        data = open(png, "rb").read()
        ok = data[:8] == b"\x89PNG\r\n\x1a\n"
        width, height = struct.unpack(">II", data[16:24])
        text = open(svg).read()
        # Non-trivial: large enough, with drawn content (paths), not an empty canvas.
        ok = ok and width >= 400 and height >= 200 and len(data) > 15000 and "<svg" in text and text.count("<path") > 20
        print("%s: %dx%d png %d bytes, svg %d paths -> %s" % (name, width, height, len(data), text.count("<path"), "ok" if ok else "FAIL"))
    else:
        print("%s: missing" % name)
    bad += not ok
sys.exit(bad)
PYEOF
echo "plots: all images rendered"
