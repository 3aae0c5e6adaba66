#!/bin/bash
# Extraction speed of the offline default (ImageNet VGG16 trunk) beside the earlier HED trunk
# (issue 14's goal: at least as fast per image). Same spl-extract, same 48 Gardens Point day_left
# images, fp32, 2 threads, the two weights alternating REPS times. The HED side needs only a
# manifest of the same shape: NetVLAD is fitted on 16 day_right images into a scratch folder
# (timing only; its descriptors are not used). Needs `make build weights` and the HED trunk
# (`make models/built/hed-bsds500-vgg16-trunk.safetensors`).
# Usage: scripts/compare-trunk-speed.sh [REPS]
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-3}
B=target/release
imagenet=models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json
hed_trunk=models/built/hed-bsds500-vgg16-trunk.safetensors
gp=data/cache/gardens_point
for f in "$imagenet" "$hed_trunk" "$gp/day_right" "$gp/day_left"; do
  [ -e "$f" ] || { echo "compare-trunk-speed: $f missing (make build weights data-gardens_point, and the HED trunk)" >&2; exit 1; }
done
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/fit" "$tmp/q"
ls "$gp/day_right" | head -16 | while read -r f; do ln -s "$PWD/$gp/day_right/$f" "$tmp/fit/"; done
ls "$gp/day_left" | head -48 | while read -r f; do ln -s "$PWD/$gp/day_left/$f" "$tmp/q/"; done
$B/spl-weights fit --trunk "$hed_trunk" --images "$tmp/fit" --clusters 8 --samples 2000 --seed 0 --force \
  --id scratch-hed-speed --description "scratch, for timing only" --input caffe-bgr --out "$tmp/hed" >/dev/null 2>&1
echo "# $(date -u +%FT%TZ) $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, git $(git rev-parse --short HEAD)"
echo "rep,weights,seconds,images_per_s"
for rep in $(seq 1 "$reps"); do
  for w in "$imagenet" "$tmp/hed.json"; do
    s=$(date +%s.%N)
    $B/spl-extract --weights "$w" --images "$tmp/q" --out "$tmp/out.npy" --precision fp32 --threads 2 --quiet --force 2>/dev/null
    e=$(date +%s.%N)
    awk -v r="$rep" -v w="$(basename "$w" .json)" -v s="$s" -v e="$e" 'BEGIN {printf "%s,%s,%.2f,%.2f\n", r, w, e - s, 48 / (e - s)}'
  done
done
