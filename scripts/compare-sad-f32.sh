#!/usr/bin/env bash
# SeqSLAM on float descriptors with --difference sad, two spl-match builds
# side by side (alternating, 3 runs each), and whether their matches agree.
# This is the path the sweeps' resampled Nordland queries take
# (SeqSLAM-SAD-pixels on the pixel descriptors, which are not bytes).
#
# One thread each (THREADS=N to change), as spl reproduce runs its stages.
#
# usage: scripts/compare-sad-f32.sh OLD_SPL_MATCH NEW_SPL_MATCH REFERENCE.npy QUERY.npy [WORKDIR]
# e.g. the Nordland 64x32 pixel descriptors of a `spl reproduce` stage cache
# (pixels-nordland-*/summer.npy and winter.npy).
set -euo pipefail
OLD=$1 NEW=$2 REF=$3 QRY=$4
WORK=${5:-$(mktemp -d)}
PY=${PYTHON:-$(dirname "$0")/../.venv/bin/python}
declare -A T
for rep in 1 2 3; do
  for side in old new; do
    bin=$OLD; [ "$side" = new ] && bin=$NEW
    t0=$(date +%s.%N)
    "$bin" seqslam --reference "$REF" --query "$QRY" --difference sad --ds 10 --threads "${THREADS:-1}" --out "$WORK/$side" --force >/dev/null 2>&1
    T[$side]="${T[$side]:-}$(printf '%.2f' "$(echo "$(date +%s.%N) - $t0" | bc)") s "
  done
done
echo "- machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores; $(date -u +%FT%TZ); ${THREADS:-1} thread(s)"
echo "- old: ${T[old]}"
echo "- new: ${T[new]}"
"$PY" - "$WORK" <<'EOF'
import csv, sys
w = sys.argv[1]
old = list(csv.reader(open(f"{w}/old/matches.csv")))[1:]
new = list(csv.reader(open(f"{w}/new/matches.csv")))[1:]
same = sum(a[1] == b[1] for a, b in zip(old, new))
conf = [abs(float(a[2]) - float(b[2])) for a, b in zip(old, new) if a[2] and b[2]]
print(f"- best matches equal for {same} of {len(old)} queries; largest confidence difference {max(conf):.2e}")
EOF
