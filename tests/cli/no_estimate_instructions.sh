#!/usr/bin/env bash
# The library's compiled code must not use the CPU's reciprocal or reciprocal-square-root estimate
# instructions (rcpps, rsqrtps, vrcp14ps, vrsqrt14ps and their scalar and double forms). Their
# results are not correctly rounded and differ between CPU vendors, so one seed would train
# differently on an AMD and an Intel machine. Eigen's default EIGEN_FAST_MATH emits them for float
# `sqrt()` and `rsqrt()`; the library uses detail/exact_sqrt.hpp instead. This scan catches any
# new use of either in the given binaries.
# Usage: no_estimate_instructions.sh BINARY...   (x86-64 only; exit 77 = skipped elsewhere)
set -euo pipefail
[ "$(uname -m)" = x86_64 ] || { echo "SKIP: the estimate instructions are an x86 matter"; exit 77; }
command -v objdump > /dev/null || { echo "FAIL: objdump not found (apt-get install binutils)"; exit 1; }
pattern='[[:space:]]v?(rcp|rsqrt)(14|28)?(ps|ss|pd|sd)[[:space:]]'
status=0
for bin in "$@"; do
  listing=$(objdump -d -C --no-show-raw-insn "$bin")
  hits=$(grep -c -E "$pattern" <<< "$listing" || true)
  if [ "$hits" -ne 0 ]; then
    echo "FAIL: $bin has $hits estimate instructions, in:"
    awk -v pat="$pattern" '/^[0-9a-f]+ <.*>:$/ {fn = $0} $0 ~ pat {print "  " fn}' <<< "$listing" | sort -u | cut -c1-200
    status=1
  else
    echo "ok: $bin ($(grep -c -E '[[:space:]]v?sqrt(ps|ss|pd|sd)[[:space:]]' <<< "$listing" || true) square-root instructions, no estimates)"
  fi
done
exit $status
