#!/usr/bin/env bash
# Encoder throughput, spl (libtorch via tch) vs PyTorch eager, side by side in one run, same weights,
# same real images (Gardens Point day_left), same 224x224 input. Which precision is fast depends on the
# CPU (bf16 needs AMX or AVX512-BF16), so the record names the CPU's instruction sets and goes to a page
# per CPU model: docs/benchmarks/encoder-<cpu>.md (docs/benchmarks/encoder.md compares them).
# Needs the default weights (make weights) and, for the PyTorch side, PyTorch in .venv
# (pip install torch==2.11.0 pillow; SPL_BENCH_TORCH=0 leaves that side out).
# REPEATS (3), BATCHES (1,8,16) and PRECISIONS (fp32,bf16) size the run: without AMX or AVX512-BF16,
# bf16 runs ~9x slower than fp32, so keep it small there, e.g. REPEATS=1 BATCHES=1,8.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd); cd "$root"
export LIBTORCH=${LIBTORCH:-$root/.libtorch/torch}
py=${SPL_PYTHON:-$root/.venv/bin/python}
weights=${SPL_WEIGHTS:-$root/models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json}
images=${SPL_BENCH_IMAGES:-$root/data/cache/gardens_point/day_left}
repeats=${REPEATS:-3}
batches=${BATCHES:-1,8,16}
precisions=${PRECISIONS:-fp32,bf16}
torch_side=${SPL_BENCH_TORCH:-1}
if [ "$torch_side" != 0 ]; then
  "$py" -c "import torch, PIL" 2>/dev/null || "$py" -m pip install --quiet torch==2.11.0 pillow
fi
[ -n "${SPL_BENCH_NO_BUILD:-}" ] || cargo build --release --quiet -p spl-encoder --example bench_encoder
out=$(mktemp)
load=$(cut -d" " -f1-3 /proc/loadavg)
started=$(date -u +%Y-%m-%dT%H:%MZ)
t0=$(date +%s)
"$root/target/release/examples/bench_encoder" "$weights" "$images" "$repeats" "$batches" "$precisions" | tee "$out"
if [ "$torch_side" != 0 ]; then
  # The input normalisation as spl applies it, read by the PyTorch side too.
  norm=$(grep '"normalisation"' "$out")
  "$py" scripts/reference/bench_encoder_torch.py "$weights" "$images" "$repeats" "$norm" | tee -a "$out"
fi
secs=$(( $(date +%s) - t0 ))
model=$(lscpu | sed -n 's/^Model name: *//p')
slug=$(echo "$model" | sed -e 's/([RrTtMm]*)//g' | tr 'A-Z' 'a-z' | sed -e 's/[^a-z0-9]\{1,\}/-/g' -e 's/^-//' -e 's/-$//')
md=${SPL_BENCH_OUT:-docs/benchmarks/encoder-${slug:-cpu}.md}
{
  echo "# Encoder throughput on $model: spl vs PyTorch eager"
  echo
  echo "Command: \`REPEATS=$repeats BATCHES=$batches PRECISIONS=$precisions SPL_BENCH_TORCH=$torch_side scripts/bench-encoder.sh\`,"
  echo "started $started, $secs s in all; $model, $(nproc) cores."
  "$py" -c "
import json
for l in open('$out'):
    r = json.loads(l)
    if 'cpu' in r:
        c = r['cpu']
        have = [f for f, on in c['flags'].items() if on]
        lack = [f for f, on in c['flags'].items() if not on]
        print(f\"CPU vendor {c['vendor']}; instruction sets (from {c['source']}): {' '.join(have) or 'none of those below'}\"
              + (f\", no {' '.join(lack)}\" if lack else '') + ';')
        print(f\"bf16 hardware (AMX or AVX512-BF16): {'yes' if r['fast_bf16'] else 'no'}; spl-extract --precision {r['auto']}.\")"
  echo "Network: VGG16 conv1_1..conv5_3 + NetVLAD, weights \`$(basename "$weights")\` (offline default, NOT the paper's weights),"
  echo "224x224 real Gardens Point day_left images, preprocessing excluded, CPU; each row is one warm-up pass and then"
  if [ "$torch_side" != 0 ]; then
    echo "REPEATS timed passes over one batch of that many images. Both sides run one after the other in this run;"
  else
    echo "REPEATS timed passes over one batch of that many images. PyTorch side left out (SPL_BENCH_TORCH=0);"
  fi
  echo "load average before the run: $load (other jobs share the cores, so absolute numbers are low; compare rows)."
  echo
  echo "| implementation | precision | batch | images/s | threads |"
  echo "|---|---|---|---|---|"
  "$py" -c "
import json
for l in open('$out'):
    r = json.loads(l)
    if 'impl' in r:
        print(f\"| {r['impl']} | {r['precision'].lower()} | {r['batch']} | {r['images_per_s']:.2f} | {r['threads']} |\")"
} > "$md"
rm -f "$out"
echo "wrote $md"
