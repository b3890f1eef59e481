#!/usr/bin/env bash
# Side-by-side timing of one SAC update: simbelief's C++ Google Benchmark
# (BUILD_DIR/bench/bench_sac_update) against the PyTorch peer
# (bench/compare/torch_sac_update.py), interleaved, all single-threaded.
#
# Usage: bench/compare/run_compare.sh BUILD_DIR
#
# Environment knobs:
#   REPEATS=3            interleaved rounds (C++, then PyTorch variants), medians over rounds
#   FREEZE=1             also run PyTorch with --freeze-q (critics frozen in the actor step)
#   PY=/usr/bin/python3  interpreter with python3-torch (Debian's; the pyenv python3 has no torch)
#   PY_SECONDS=1.0       seconds per PyTorch repetition;  PY_REPS=5  repetitions per process
#   BENCH_ARGS=...       extra arguments for bench_sac_update (e.g. --benchmark_min_time=0.5)
#   CPP_UNSET_CORETYPE=1 run the C++ binary under env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE too
#                        (default: the machine's environment as is)
#   OUTDIR=dir           where raw outputs go (default: a new mktemp -d directory; kept)
#
# PyTorch variants per round:
#   env   : the machine's environment as is (OPENBLAS_CORETYPE=Haswell here -> AVX2 kernels)
#   auto  : env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE (OpenBLAS picks its AVX-512 kernels;
#           PyTorch's best setting on this machine)
#   env_freeze / auto_freeze : the same with --freeze-q (FREEZE=1)
# Exit status: 0 on success (also when the PyTorch peer is skipped), 2 when the C++
# binary is missing or fails, 1 on other errors.
set -u

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"

if [ $# -lt 1 ]; then
  echo "usage: $0 BUILD_DIR   (env: REPEATS=3 FREEZE=0|1 PY=/usr/bin/python3 PY_SECONDS=1.0 PY_REPS=5)" >&2
  exit 2
fi
BUILD_DIR="$1"
BIN="$BUILD_DIR/bench/bench_sac_update"
REPEATS="${REPEATS:-3}"
FREEZE="${FREEZE:-0}"
PY="${PY:-/usr/bin/python3}"
PY_SECONDS="${PY_SECONDS:-1.0}"
PY_REPS="${PY_REPS:-5}"
BENCH_ARGS="${BENCH_ARGS:-}"
CPP_UNSET_CORETYPE="${CPP_UNSET_CORETYPE:-0}"
FILTER='BM_SACUpdate(Point|Cheetah)/(256|4096)(/real_time)?$'

if [ ! -x "$BIN" ]; then
  echo "error: C++ benchmark not found: expected an executable at $BIN" >&2
  echo "       (build it first, e.g. cmake --build $BUILD_DIR --target bench_sac_update)" >&2
  exit 2
fi

OUTDIR="${OUTDIR:-$(mktemp -d /tmp/sac_compare.XXXXXX)}"
mkdir -p "$OUTDIR" || exit 1
# Table helper needs only the standard library; any python3 will do.
TABLE_PY="$(command -v python3 || echo "$PY")"

HAVE_TORCH=1
if ! "$PY" -c 'import torch' >/dev/null 2>&1; then
  HAVE_TORCH=0
fi

# Single-threaded for both sides.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1

CPP_PREFIX=()
if [ "$CPP_UNSET_CORETYPE" = 1 ]; then
  CPP_PREFIX=(env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE)
fi

VARIANTS=(env auto)
if [ "$FREEZE" = 1 ]; then
  VARIANTS+=(env_freeze auto_freeze)
fi

run_py() {  # variant round
  local var="$1" i="$2" prefix=() extra=()
  case "$var" in
    auto*) prefix=(env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE) ;;
  esac
  case "$var" in
    *_freeze) extra=(--freeze-q) ;;
  esac
  local out="$OUTDIR/py_${var}_${i}.jsonl"
  echo "[round $i] PyTorch ($var): ${prefix[*]} $PY torch_sac_update.py --config point,cheetah --rows 256,4096 --threads 1 --seconds $PY_SECONDS --repetitions $PY_REPS --json ${extra[*]}"
  if ! "${prefix[@]}" "$PY" "$HERE/torch_sac_update.py" --config point,cheetah --rows 256,4096 \
        --threads 1 --seconds "$PY_SECONDS" --repetitions "$PY_REPS" --json "${extra[@]}" \
        >"$out" 2>"$OUTDIR/py_${var}_${i}.log"; then
    echo "warning: PyTorch run failed ($var, round $i); see $OUTDIR/py_${var}_${i}.log" >&2
  fi
}

echo "raw outputs: $OUTDIR"
echo "C++: $BIN   PyTorch: $PY (torch importable: $([ $HAVE_TORCH = 1 ] && echo yes || echo no))"
echo "OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-<unset>} OPENBLAS_L2_SIZE=${OPENBLAS_L2_SIZE:-<unset>}; OMP/OPENBLAS/MKL threads = 1; REPEATS=$REPEATS FREEZE=$FREEZE"

for i in $(seq 1 "$REPEATS"); do
  echo "[round $i] C++: ${CPP_PREFIX[*]} $BIN --benchmark_filter='$FILTER' --benchmark_format=json $BENCH_ARGS"
  # shellcheck disable=SC2086
  if ! "${CPP_PREFIX[@]}" "$BIN" --benchmark_filter="$FILTER" --benchmark_format=json $BENCH_ARGS \
        >"$OUTDIR/cpp_${i}.json" 2>"$OUTDIR/cpp_${i}.log"; then
    echo "error: $BIN failed (round $i); see $OUTDIR/cpp_${i}.log" >&2
    cat "$OUTDIR/cpp_${i}.log" >&2
    exit 2
  fi
  if [ $HAVE_TORCH = 1 ]; then
    for var in "${VARIANTS[@]}"; do
      run_py "$var" "$i"
    done
  fi
done

"$TABLE_PY" "$HERE/compare_table.py" "$OUTDIR"
rc=$?

if [ $HAVE_TORCH = 0 ]; then
  echo
  echo "PyTorch peer skipped: python3-torch is not installed (apt-get install python3-torch libopenblas0-pthread)"
  exit 0
fi
exit $rc
