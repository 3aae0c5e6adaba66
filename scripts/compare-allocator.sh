#!/bin/bash
# spl-extract and spl-localize with glibc's default mmap/trim thresholds beside the raised ones
# spl_torch::alloc sets (rustdoc of spl_torch::alloc). The same binaries run both sides:
# GLIBC_TUNABLES set to a no-op value (glibc.malloc.perturb=0, the default) counts as the
# user's own allocator settings, so spl_torch leaves glibc's defaults alone. Sides alternate
# REPS times; each row gives wall, user and system seconds and minor page faults
# (/usr/bin/time). Needs `make build weights data-gardens_point`; the localisation side also
# needs Nordland's pixel descriptors and an SPL model (NORDLAND_DIR with summer.npy, winter.npy,
# positions.csv and model.json; skipped when unset).
# Usage: scripts/compare-allocator.sh [REPS]
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-3}
B=target/release
w=models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json
gp=data/cache/gardens_point/day_left
for f in "$w" "$gp" /usr/bin/time; do
  [ -e "$f" ] || { echo "compare-allocator: $f missing (make build weights data-gardens_point)" >&2; exit 1; }
done
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
ls "$gp" | head -32 | sed "s|^|$PWD/$gp/|" > "$tmp/images.txt"
echo "# $(date -u +%FT%TZ) $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, git $(git rev-parse --short HEAD), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "rep,tool,thresholds,wall_s,user_s,sys_s,minor_faults,max_rss_kb"
run() { # rep tool side command...
  local rep=$1 tool=$2 side=$3; shift 3
  local envs=()
  [ "$side" = glibc-default ] && envs=(GLIBC_TUNABLES=glibc.malloc.perturb=0)
  env "${envs[@]}" /usr/bin/time -o "$tmp/t" -f "%e,%U,%S,%R,%M" "$@" >/dev/null 2>&1
  echo "$rep,$tool,$side,$(cat "$tmp/t")"
}
for rep in $(seq 1 "$reps"); do
  for side in glibc-default raised; do
    run "$rep" spl-extract-32-images "$side" $B/spl-extract --weights "$w" --list "$tmp/images.txt" \
      --out "$tmp/d-$side-$rep.npy" --precision fp32 --threads 1 --quiet
    if [ -n "${NORDLAND_DIR:-}" ]; then
      n=$NORDLAND_DIR
      run "$rep" spl-localize-nordland "$side" $B/spl-localize --model "$n/model.json" --query "$n/winter.npy" \
        --positions "$n/positions.csv" --out "$tmp/l-$side-$rep" --threads 1 --force
    fi
  done
done
cmp -s "$tmp/d-glibc-default-1.npy" "$tmp/d-raised-1.npy" && echo "# descriptors: byte-identical on both sides" \
  || { echo "# descriptors DIFFER between the sides" >&2; exit 1; }
