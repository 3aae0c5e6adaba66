#!/usr/bin/env bash
# MCN and VPR at 3,576 x 3,576 (issue 16's speed goal: < 5 s each), and VPR beside its authors' C++.
#
# Usage: scripts/reference/bench_mcn_vpr.sh WORK [OLD_SPL_MATCH] [VPR_DRIVER] [GP_DESCRIPTORS_DIR]
#   WORK               scratch folder (inputs are written there once)
#   OLD_SPL_MATCH      another spl-match build to time MCN beside (e.g. one built at an older commit)
#   VPR_DRIVER         the reference's driver, built as crates/spl-baselines/tests/fixtures/vpr/README.md says
#   GP_DESCRIPTORS_DIR folder with Gardens Point day_left.npy, day_right.npy, night_right.npy
# Inputs (numpy seeds fixed): an AR(1) route of 3,576 4,096-d frames (x <- 0.9 x + 0.44 N(0, 1)) as the
# reference, the route plus N(0, 0.5^2) noise as a query that follows it, and i.i.d. N(0, 1) frames as
# a query that matches nothing (VPR is lost and relocalises at every frame: its worst case).
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
work="$1"; old="${2:-}"; driver="${3:-}"; gp="${4:-}"
py="$here/.venv/bin/python"
new="$here/target/release/spl-match"
mkdir -p "$work"
[ -f "$work/route.npy" ] || "$py" - "$work" <<'PY'
import sys, numpy as np
w = sys.argv[1]
rng = np.random.default_rng(1)
n, d = 3576, 4096
x = np.empty((n, d), np.float32); v = rng.standard_normal(d).astype(np.float32)
for i in range(n):
    v = 0.9 * v + 0.44 * rng.standard_normal(d).astype(np.float32); x[i] = v
np.save(w + "/route.npy", x)
np.save(w + "/route_noisy.npy", (x + 0.5 * rng.standard_normal((n, d))).astype(np.float32))
np.save(w + "/iid.npy", np.random.default_rng(3).standard_normal((n, d)).astype(np.float32))
PY
seconds() { "$py" -c "import json,sys; print('%.2f' % json.load(open(sys.argv[1]))['timings_s']['match'])" "$1/run.json"; }
echo "machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores; $(date -u +%FT%TZ); load: $(cut -d' ' -f1-3 /proc/loadavg)"
for round in 1 2 3; do
  "$new" mcn --reference "$work/route.npy" --query "$work/route_noisy.npy" --out "$work/mcn-new" --force --quiet
  line="round $round: MCN (Hadamard, default) $(seconds "$work/mcn-new") s"
  "$new" mcn --reference "$work/route.npy" --query "$work/route_noisy.npy" --out "$work/mcn-gauss" --force --quiet --projection gaussian
  line="$line; MCN --projection gaussian $(seconds "$work/mcn-gauss") s"
  if [ -n "$old" ]; then
    "$old" mcn --reference "$work/route.npy" --query "$work/route_noisy.npy" --out "$work/mcn-old" --force --quiet
    line="$line; older build (Gaussian) $(seconds "$work/mcn-old") s"
    cmp -s "$work/mcn-old/scores.npy" "$work/mcn-gauss/scores.npy" && line="$line (same scores.npy as --projection gaussian)"
  fi
  echo "$line"
done
for q in route_noisy iid; do
  "$new" vpr --reference "$work/route.npy" --query "$work/$q.npy" --out "$work/vpr-$q" --force --quiet
  echo "VPR 3,576 x 3,576, query $q: $(seconds "$work/vpr-$q") s"
done
if [ -n "$driver" ] && [ -n "$gp" ]; then
  for pair in "day_right day_left" "day_left night_right" "day_right night_right"; do
    set -- $pair
    "$py" "$here/scripts/reference/vpr_bench.py" "$driver" "$new" "$gp/$1.npy" "$gp/$2.npy" "$work/vpr-gp-$1-$2" 2>/dev/null
  done
fi
