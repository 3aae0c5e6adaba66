#!/usr/bin/env bash
# GPU check (issue 31): the same extraction, training and localisation on CUDA and on the CPU, on
# real Gardens Point images, checked to agree, with the times of each. One command, under 10 minutes.
#
#   scripts/gpu-check.sh            CPU half, then the CUDA half when a GPU is visible
#   scripts/gpu-check.sh --cpu-only the CPU half on 16 images (what `make test` runs: it checks the
#                                   script itself on a machine without a GPU)
#
# The CUDA half needs libtorch with its CUDA libraries. Our set-up (scripts/setup-libtorch.sh) strips
# them from the PyPI torch wheel; here the whole wheel and its CUDA dependencies are installed into a
# throwaway virtualenv (.cache/gpu-check/venv, several GB) and the binaries find libtorch_cuda.so
# through LD_LIBRARY_PATH (they open it at start-up; see the README's GPU section).
#
# Checks, each printed as a line: fp32 descriptors on CUDA and on the CPU agree (1 - cos <= 1e-4 per
# row); bf16 descriptors on CUDA are near fp32 (1 - cos <= 1e-2); one SPL model, trained on the CPU,
# names the same best reference for every query on CUDA as on the CPU; SPL trained on CUDA is timed.
# Weights: the offline default (models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json), NOT
# the paper's weights. Record a GPU run's output in BENCHMARKS.md.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cpu_only=0
[ "${1:-}" = "--cpu-only" ] && cpu_only=1
bin=$root/target/release
py=${SPL_PYTHON:-$root/.venv/bin/python}
weights=${SPL_WEIGHTS:-$root/models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json}
gp=$root/data/cache/gardens_point
frames=${GPU_CHECK_FRAMES:-200}
[ "$cpu_only" = 1 ] && frames=16
epochs=${GPU_CHECK_EPOCHS:-20}
[ "$cpu_only" = 1 ] && epochs=2
for need in "$bin/spl-extract" "$bin/spl-train" "$bin/spl-localize" "$weights" "$gp/day_left" "$gp/night_right"; do
  [ -e "$need" ] || { echo "gpu-check: $need is missing: run make build weights data-gardens_point first" >&2; exit 1; }
done
work=$(mktemp -d "${TMPDIR:-/tmp}/spl-gpu-check.XXXXXX")
trap 'rm -rf "$work"' EXIT
for t in day_left night_right; do
  ls "$gp/$t" | sort | head -n "$frames" | sed "s#^#$gp/$t/#" > "$work/$t.txt"
done
head -n "$frames" "$gp/positions_synthetic.csv" > "$work/positions.csv"
secs() { local t0=$1; echo $(( $(date +%s%N) / 1000000 - t0 )); }
now() { echo $(( $(date +%s%N) / 1000000 )); }

# One side: extraction (fp32, and bf16 where asked), SPL training and localisation on DEVICE.
run_side() {
  local device=$1 precisions=$2 out=$work/$1
  mkdir -p "$out"
  for p in $precisions; do
    for t in day_left night_right; do
      local t0; t0=$(now)
      "$bin/spl-extract" --weights "$weights" --list "$work/$t.txt" --out "$out/$t-$p.npy" \
        --precision "$p" --device "$device" --quiet
      echo "gpu-check: time $device extract $p $t ($frames images): $(secs "$t0") ms"
    done
  done
  local t0; t0=$(now)
  "$bin/spl-train" --reference "$out/day_left-fp32.npy" --positions "$work/positions.csv" \
    --out "$out/spl" --epochs "$epochs" --tw 10 --device "$device" --quiet
  echo "gpu-check: time $device train SPL ($epochs epochs, $frames places): $(secs "$t0") ms"
}

# Localisation of the CPU-trained model on DEVICE (one model, so the best matches must agree).
localise() {
  local device=$1 t0; t0=$(now)
  "$bin/spl-localize" --model "$work/cpu/spl" --query "$work/cpu/night_right-fp32.npy" \
    --positions "$work/positions.csv" --out "$work/localise-$device" --device "$device"
  echo "gpu-check: time $device localise ($frames queries): $(secs "$t0") ms"
}

# 1 - cos per row of two descriptor files, at most LIMIT; prints the worst.
agree() {
  "$py" - "$1" "$2" "$3" "$4" <<'PY'
import sys, numpy as np
a, b, limit, what = np.load(sys.argv[1]), np.load(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
assert a.shape == b.shape, f"{what}: shapes {a.shape} and {b.shape}"
cos = (a * b).sum(1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
worst = float((1 - cos).max())
print(f"gpu-check: {what}: worst 1 - cos {worst:.2e} over {len(a)} rows (limit {limit:g})")
sys.exit(0 if worst <= limit else 1)
PY
}

# The same best reference for every query in two localisations (WHAT names them).
same_matches() {
  "$py" - "$1/matches.csv" "$2/matches.csv" "$3" <<'PY'
import sys
rows = [[l.strip() for l in open(p) if l.strip() and not l[0].isalpha()] for p in sys.argv[1:3]]
best = [[r.split(",")[:2] for r in rs] for rs in rows]
same = sum(a == b for a, b in zip(*best))
print(f"gpu-check: {sys.argv[3]}: {same} of {len(best[0])} queries name the same best reference")
sys.exit(0 if same == len(best[0]) == len(best[1]) else 1)
PY
}

echo "gpu-check: CPU half: $frames Gardens Point images per traversal, weights $(basename "$weights") (NOT the paper's)"
run_side cpu fp32
localise cpu
[ -s "$work/localise-cpu/matches.csv" ] || { echo "gpu-check: the CPU localisation wrote no matches.csv" >&2; exit 1; }
if [ "$cpu_only" = 1 ]; then
  # The comparisons themselves, on the CPU side against itself.
  agree "$work/cpu/day_left-fp32.npy" "$work/cpu/day_left-fp32.npy" 1e-4 "self-check, fp32 day_left"
  same_matches "$work/localise-cpu" "$work/localise-cpu" "self-check, localisation on the CPU"
  echo "gpu-check: --cpu-only: the CUDA half is skipped; CPU half ok"
  exit 0
fi
if ! command -v nvidia-smi >/dev/null 2>&1 || ! nvidia-smi -L >/dev/null 2>&1; then
  echo "gpu-check: no GPU visible (nvidia-smi lists none): the CUDA half is skipped; CPU half ok"
  exit 0
fi
nvidia-smi -L
venv=$root/.cache/gpu-check/venv
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import torch" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet torch==2.11.0
fi
site=$("$venv/bin/python" -c "import site; print(site.getsitepackages()[0])")
cuda_libs=$site/torch/lib
for d in "$site"/nvidia/*/lib "$site"/nvidia/*/*/lib; do [ -d "$d" ] && cuda_libs=$cuda_libs:$d; done
export LD_LIBRARY_PATH=$cuda_libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
run_side cuda "fp32 bf16"
localise cuda
status=0
for t in day_left night_right; do
  agree "$work/cpu/$t-fp32.npy" "$work/cuda/$t-fp32.npy" 1e-4 "fp32 $t, CUDA against CPU" || status=1
  agree "$work/cuda/$t-fp32.npy" "$work/cuda/$t-bf16.npy" 1e-2 "bf16 $t against fp32, CUDA" || status=1
done
same_matches "$work/localise-cpu" "$work/localise-cuda" "localisation on CUDA and on the CPU" || status=1
[ "$status" = 0 ] && echo "gpu-check: CUDA and CPU agree" || echo "gpu-check: CUDA and CPU DISAGREE (lines above)" >&2
exit "$status"
