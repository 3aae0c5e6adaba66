#!/usr/bin/env bash
# Cold release builds with and without the workspace's profile overrides for
# the two C/C++ build scripts (torch-sys's libtorch wrapper, zstd-sys), one
# after the other on the same machine, then the spl-model benchmark example of
# spl-train of each build run alternately (one Nordland epoch in mini-batches
# of 64, the op-heaviest training `spl reproduce` does, so the one most
# exposed to the wrapper's per-call cost), to show that training is as fast.
#
# "base" is Cargo's default for those packages (opt-level 3 and the
# workspace's debug = "line-tables-only"), set back with --config; "new" is
# Cargo.toml as committed (opt-level 0, no debug info). Each side builds into
# its own fresh target folder, so both are cold. Needs libtorch
# (`make libtorch`), and descriptors with positions to train on, e.g. the
# Nordland 64x32 summer pixel descriptors and positions from a `spl reproduce`
# stage cache (`pixels-nordland-*/summer.npy`,
# `inputs/nordland_64x32-summer-positions-m.csv`).
#
# usage: scripts/compare-build-profile.sh DESCRIPTORS.npy POSITIONS.csv [WORKDIR]
# Prints a Markdown table; the per-unit timings stay in WORKDIR/*/cargo-timings.
set -euo pipefail
cd "$(dirname "$0")/.."
export LIBTORCH=${LIBTORCH:-$PWD/.libtorch/torch}
DESC=$(realpath "$1")
POS=$(realpath "$2")
WORK=${3:-$(mktemp -d)}
mkdir -p "$WORK"
BASE_CONFIG=()
for p in torch-sys zstd-sys; do
  BASE_CONFIG+=(--config "profile.release.package.$p.opt-level=3"
    --config "profile.release.package.$p.debug=\"line-tables-only\"")
done

build() { # side, extra cargo args...
  local side=$1; shift
  local t0 t1
  t0=$(date +%s.%N)
  CARGO_TARGET_DIR="$WORK/$side" cargo build --release --workspace --timings "$@" >"$WORK/$side.build.log" 2>&1
  t1=$(date +%s.%N)
  echo "$t1 - $t0" | bc
}

unit() { # side, unit name: seconds of its build-script run from cargo's timing report
  python3 - "$WORK/$1/cargo-timings" "$2" <<'EOF'
import glob, json, re, sys
html = open(sorted(glob.glob(sys.argv[1] + "/cargo-timing-*.html"))[-1]).read()
units = json.loads(re.search(r"const UNIT_DATA = (\[.*?\]);\n", html, re.S).group(1))
print(" + ".join(f"{u['duration']:.1f}" for u in units
                 if u["name"] == sys.argv[2] and "run-custom-build" in u.get("mode", "")))
EOF
}

echo "building base (opt-level 3, line tables) into $WORK/base" >&2
B=$(build base "${BASE_CONFIG[@]}")
echo "building new (Cargo.toml as committed) into $WORK/new" >&2
N=$(build new)

declare -A EPOCH
for rep in 1 2; do
  for side in base new; do
    echo "spl-train, $side, run $rep" >&2
    t0=$(date +%s.%N)
    "$WORK/$side/release/spl-train" --reference "$DESC" --positions "$POS" --out "$WORK/train-$side" \
      --arch spl --inputs both --tw 10 --epochs 1 --batch-size 64 --lr 3e-3 --position-weight 30 \
      --seed 0 --device cpu --threads 1 --quiet --force >/dev/null
    EPOCH[$side-$rep]=$(printf %.1f "$(echo "$(date +%s.%N) - $t0" | bc)")
  done
done

echo "- machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores; $(date -u +%FT%TZ); commit $(git rev-parse --short HEAD)"
echo
echo "| side | cold \`cargo build --release --workspace\` | torch-sys build script | zstd-sys build scripts | \`spl-train\`, 1 epoch, run 1 | run 2 |"
echo "|---|---:|---:|---:|---|---|"
echo "| base (opt-level 3, line tables) | $(printf %.0f "$B") s | $(unit base torch-sys) s | $(unit base zstd-sys) s | ${EPOCH[base-1]} s | ${EPOCH[base-2]} s |"
echo "| new (opt-level 0, no debug info) | $(printf %.0f "$N") s | $(unit new torch-sys) s | $(unit new zstd-sys) s | ${EPOCH[new-1]} s | ${EPOCH[new-2]} s |"
