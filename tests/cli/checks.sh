# Shared by the end-to-end scripts (sourced, not run): a scratch folder removed on exit, and checks
# that count failures instead of stopping at the first.
#   check NAME 'SHELL CONDITION'                  ok/FAIL line; a failure counts
#   expect_error NAME 'EXPECTED TEXT' COMMAND...  the command must fail and print the text
#   finish_checks                                 exits 1 if anything failed
#   digest RUN_DIR                                tools/fingerprint.py's digest of a run folder
#   killed_and_resumed BIN OUT ARGS...            BIN ARGS... --checkpoint-every 1 --out OUT, killed with
#                                                 SIGKILL once a checkpoint exists, then --resume OUT
#                                                 (its output in OUT.resume.log)
# The sourcing script sets -euo pipefail first.
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fails=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAIL: $1"; fails=$((fails + 1)); fi; }
expect_error() {  # name, expected text, command...
  local name="$1" text="$2"
  shift 2
  if "$@" > "$dir/err.log" 2>&1; then echo "FAIL: $name (accepted)"; fails=$((fails + 1)); return; fi
  if grep -qF -- "$text" "$dir/err.log"; then echo "ok: $name"; else
    echo "FAIL: $name: expected '$text' in:"; cat "$dir/err.log"; fails=$((fails + 1)); fi
}
finish_checks() {
  if [ "$fails" -ne 0 ]; then echo "$fails check(s) failed"; exit 1; fi
}
digest() { python3 "$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)/tools/fingerprint.py" "$1" | cut -d' ' -f1; }
killed_and_resumed() {  # bin, out, args...
  local bin="$1" out="$2"
  shift 2
  "$bin" "$@" --checkpoint-every 1 --out "$out" > /dev/null &
  local pid=$!
  while [ ! -f "$out/checkpoints/latest.ckpt" ] && kill -0 "$pid" 2>/dev/null; do sleep 0.02; done
  kill -9 "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  "$bin" --resume "$out" > "$out.resume.log"
}
