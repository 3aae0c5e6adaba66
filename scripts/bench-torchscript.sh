#!/usr/bin/env bash
# spl-extract through a TorchScript network (--model NET.pt, tch's CModule) against the native
# encoder on the same network: our VGG16-NetVLAD with the offline default weights (NOT the paper's
# weights), exported as TorchScript by scripts/make_torchscript_fixtures.py --vgg. Both sides are the
# whole `spl-extract` command on the same real images (Gardens Point day_left, 224x224, fp32, CPU),
# run alternately ROUNDS times in one run (A B A B ...), so that drift of the machine falls on both.
# Prints every time, the ratio of the medians and the worst 1 - cos between the two outputs' rows,
# and appends the record to docs/benchmarks/torchscript.md.
# Needs models/built/<weights>.pt: without it the script makes it once in a throwaway virtualenv
# with torch 2.11.0 (.cache/torchscript-export/, ~1 GB download), as the fixtures' README says.
# IMAGES (40) and ROUNDS (3) size the run.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd); cd "$root"
export LIBTORCH=${LIBTORCH:-$root/.libtorch/torch}
weights=${SPL_WEIGHTS:-$root/models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json}
net=${weights%.json}.pt
images=${IMAGES:-40}
rounds=${ROUNDS:-3}
src=$root/data/cache/gardens_point/day_left
[ -d "$src" ] || { echo "no $src: run make data-gardens_point" >&2; exit 1; }
if [ ! -f "$net" ]; then
  venv=$root/.cache/torchscript-export
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/python" -c "import torch" 2>/dev/null || "$venv/bin/pip" install --quiet torch==2.11.0 numpy safetensors
  "$venv/bin/python" scripts/make_torchscript_fixtures.py --vgg "$weights"
fi
[ -n "${SPL_BENCH_NO_BUILD:-}" ] || cargo build --release --quiet -p spl-encoder --bin spl-extract
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
ls "$src" | sort | head -n "$images" | sed "s|^|$src/|" > "$work/list.txt"
extract() { # $1: native|torchscript, $2: output
  local side=(--weights "$weights")
  [ "$1" = torchscript ] && side=(--model "$net")
  local t0 t1; t0=$(date +%s%N)
  "$root/target/release/spl-extract" "${side[@]}" --list "$work/list.txt" --out "$2" \
    --precision fp32 --device cpu --batch-size 8 --force --quiet
  t1=$(date +%s%N)
  python3 -c "print(f'{($t1 - $t0) / 1e9:.2f}')"
}
started=$(date -u +%Y-%m-%dT%H:%MZ)
load=$(cut -d" " -f1-3 /proc/loadavg)
native=(); torchscript=()
for r in $(seq "$rounds"); do
  native+=("$(extract native "$work/native.npy")")
  torchscript+=("$(extract torchscript "$work/torchscript.npy")")
  echo "round $r: native ${native[-1]} s, torchscript ${torchscript[-1]} s"
done
summary=$(python3 - "$work/native.npy" "$work/torchscript.npy" "${native[*]}" "${torchscript[*]}" <<'PY'
import struct, sys, statistics, math
def npy(p):
    b = open(p, 'rb').read()
    n = struct.unpack('<H', b[8:10])[0]
    h = b[10:10 + n].decode()
    shape = tuple(int(x) for x in h.split('(')[1].split(')')[0].split(',') if x.strip())
    vals = struct.unpack(f'<{shape[0] * shape[1]}f', b[10 + n:])
    return [vals[i * shape[1]:(i + 1) * shape[1]] for i in range(shape[0])], shape
a, sa = npy(sys.argv[1]); b, sb = npy(sys.argv[2])
assert sa == sb, (sa, sb)
def cos(x, y):
    return sum(p * q for p, q in zip(x, y)) / math.sqrt(sum(p * p for p in x) * sum(q * q for q in y))
worst = max(1 - cos(x, y) for x, y in zip(a, b))
n = [float(x) for x in sys.argv[3].split()]; t = [float(x) for x in sys.argv[4].split()]
mn, mt = statistics.median(n), statistics.median(t)
print(f"{sa[0]} images, {sa[1]}-d; median native {mn:.2f} s, torchscript {mt:.2f} s; "
      f"torchscript/native {mt / mn:.3f}; best {min(t) / min(n):.3f}; worst 1 - cos {worst:.1e}")
PY
)
echo "$summary"
model=$(lscpu | sed -n 's/^Model name: *//p')
{
  echo
  echo "## $started, $model, $(nproc) cores (load before: $load)"
  echo
  echo "\`IMAGES=$images ROUNDS=$rounds scripts/bench-torchscript.sh\`: whole \`spl-extract\` runs (fp32, CPU, batch 8,"
  echo "224x224 Gardens Point day_left), native encoder vs \`--model $(basename "$net")\` (the same network"
  echo "and weights, $(basename "$weights" .json): NOT the paper's weights), alternating."
  echo
  echo "- native: ${native[*]} s"
  echo "- torchscript: ${torchscript[*]} s"
  echo "- $summary"
} >> docs/benchmarks/torchscript.md
echo "appended to docs/benchmarks/torchscript.md"
