#!/usr/bin/env bash
# Benchmark of the Python package spl (issue 32's goals), both sides in one run:
# 1. overhead: spl.seqslam (difference="cosine") and spl.evaluate beside spl-match seqslam and
#    spl-eval evaluate on the same 3,576 × 3,576 inputs (4,096-d float32, synthetic);
# 2. each function beside a straightforward numpy implementation of the Python code it replaces
#    (VPR_Tutorial's createPR + recallAtK, Delta Descriptors, OpenSeqSLAM), each result checked
#    against spl's before any time is reported.
# The work is in scripts/reference/bench_python.py (its docstring lists the settings).
#
# Usage: scripts/bench-python.sh
#   N=3576 DIM=4096 ROUNDS=5 EVAL_ROUNDS=10 SEQ_N=0 (= N) SEQ_ROUNDS=2 LOOP_N=1000 LOOP_ROUNDS=1 NOISE=20
#   SPL_PYTHON   the Python with spl installed (default .cache/python/env/bin/python; made by
#                `make python` when missing)
#   SPL_BIN      folder of spl-match and spl-eval (default target/release; built when missing)
# The Markdown report goes to stdout and to results/bench-python-<date>.md.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd); cd "$root"
py=${SPL_PYTHON:-$root/.cache/python/env/bin/python}
export SPL_BIN=${SPL_BIN:-$root/target/release}
if ! [ -x "$py" ] || ! "$py" -c "import spl" 2>/dev/null; then
  make python >&2
fi
if ! [ -x "$SPL_BIN/spl-match" ] || ! [ -x "$SPL_BIN/spl-eval" ]; then
  cargo build --release --quiet -p spl-baselines -p spl-eval >&2
fi
mkdir -p results
out=results/bench-python-$(date -u +%Y%m%dT%H%M%SZ).md
{
  echo "Command: \`$(for v in N DIM ROUNDS EVAL_ROUNDS SEQ_N SEQ_ROUNDS LOOP_N LOOP_ROUNDS NOISE; do [ -n "${!v:-}" ] && printf '%s=%s ' "$v" "${!v}"; done)scripts/bench-python.sh\`; commit $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- crates || echo "+dirty crates/"); $(rustc --version 2>/dev/null || echo "rustc ?")."
  echo
  "$py" scripts/reference/bench_python.py
} | tee "$out"
echo "report written to $out" >&2
