#!/usr/bin/env bash
# Per-frame latency of the streaming fusion filter (spl_baselines::FusionFilter):
# the filter alone (similarities given) and with the similarities, with and
# without positions, on a synthetic route (default 3,576 places x 4,096-d).
#
# Usage: scripts/bench-fusion.sh [-- --places N --dim D --frames F]
# The Markdown table goes to stdout and to results/bench-fusion-<date>.md with
# the machine, commit and load in its header.
set -euo pipefail
cd "$(dirname "$0")/.."
out=results/bench-fusion-$(date -u +%Y%m%dT%H%M%SZ).md
mkdir -p results
cargo build --release -p spl-baselines --benches >&2
{
  echo "<!-- $(date -u +%Y-%m-%dT%H:%M:%SZ); $(nproc) cores;$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2);"
  echo "     commit $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- crates/spl-baselines || echo "+dirty"); $(rustc --version);"
  echo "     load average at start: $(cut -d' ' -f1-3 /proc/loadavg) -->"
} | tee "$out"
cargo bench -p spl-baselines --bench fusion -- "$@" | tee -a "$out"
echo "load average at end: $(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$out"
echo "report written to $out" >&2
