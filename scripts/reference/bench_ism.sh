#!/usr/bin/env bash
# ISM speed: spl's Rust matcher beside the authors' Python code (ovysotska/image_sequence_matcher),
# in one run on one machine. Prints the date, the CPU, the load, then the Rust timings (the ignored
# release-build test ism_timing_3576_frames: 3,576 x 3,576 from a random similarity matrix and
# from random 4,096-d descriptors, and the search alone on random N x N costs, best of 5), then
# the Python code's on random N x N costs (ism_fixture.py --time: wall and CPU seconds).
#
# Usage: scripts/reference/bench_ism.sh REFERENCE_CHECKOUT [PYTHON] [SIZES]
#   REFERENCE_CHECKOUT  a work tree of the reference repository (nothing is fetched)
#   PYTHON              an interpreter with numpy and matplotlib (default: python3)
#   SIZES               the Python code's sizes (default: "250 500 1000"; it holds its graph in
#                       Python dicts, ~1.8 GB at 1,000, so 3,576 would need ~22 GB)
set -euo pipefail
ref=${1:?usage: bench_ism.sh REFERENCE_CHECKOUT [PYTHON] [SIZES]}
py=${2:-python3}
sizes=${3:-250 500 1000}
cd "$(dirname "$0")/../.."
echo "date: $(date -u '+%F %H:%M UTC')"
echo "machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores"
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
cargo test --release -q -p spl-baselines --test it -- --ignored --nocapture ism_timing 2>&1 \
    | grep -E '^ism'
# shellcheck disable=SC2086
"$py" "scripts/reference/ism_fixture.py" "$ref" --time $sizes
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
