#!/usr/bin/env bash
# Benchmark of the SPL network (spl-model): seconds per training epoch (fast
# path vs nn::lstm path vs PyTorch eager) at Gardens Point and Nordland 0.1 fps
# sizes, inference over 3,576 and 35,768 query frames, streaming latency.
# Writes docs/benchmarks/model.md (keeping its hand-written "## History"
# section). Needs the offline data mirror and the project's .venv (torch) for
# the PyTorch side.
#
# usage: [THREADS=N] scripts/bench-model.sh [EPOCHS_GP] [EPOCHS_NL]
# THREADS sets the intra-op threads of both sides (OMP_NUM_THREADS,
# MKL_NUM_THREADS); default: libtorch's and PyTorch's own choice. On a
# machine shared with other jobs, one thread each is the steadier comparison.
set -euo pipefail
cd "$(dirname "$0")/.."
E_GP=${1:-5}
E_NL=${2:-2}
export LIBTORCH=${LIBTORCH:-$PWD/.libtorch/torch}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$PWD/target/model}
PY=${PYTHON:-$PWD/.venv/bin/python}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT

"$PY" -c "import torch" 2>/dev/null || "$PY" -m pip install --quiet torch==2.11.0
cargo build --release -p spl-model --example bench
if [ -n "${THREADS:-}" ]; then
  export OMP_NUM_THREADS=$THREADS MKL_NUM_THREADS=$THREADS
fi
cut -d' ' -f1-3 /proc/loadavg > "$WORK/load_start"
# The hand-written "## History" section of the previous file is kept.
sed -n '/^## History/,$p' docs/benchmarks/model.md 2>/dev/null > "$WORK/history" || true
BIN="$CARGO_TARGET_DIR/release/examples/bench"
CMD_RS="$BIN $WORK $E_GP $E_NL"
CMD_PY="$PY crates/spl-model/bench/pytorch_bench.py $WORK $E_GP $E_NL"
echo "running: $CMD_RS" >&2
$CMD_RS | tee "$WORK/rust.jsonl" >&2
echo "running: $CMD_PY" >&2
$CMD_PY | tee "$WORK/py.jsonl" >&2

"$PY" - "$WORK/rust.jsonl" "$WORK/py.jsonl" "$E_GP" "$E_NL" "$(cat "$WORK/load_start")" "${THREADS:-}" > docs/benchmarks/model.md <<'PYEOF'
import json, subprocess, sys, datetime
rs = [json.loads(l) for l in open(sys.argv[1])]
py = [json.loads(l) for l in open(sys.argv[2])]
e_gp, e_nl, load_start, threads_env = sys.argv[3], sys.argv[4], sys.argv[5], sys.argv[6]
cpu = subprocess.run("lscpu | grep 'Model name'", shell=True, capture_output=True, text=True).stdout.split(":", 1)[-1].strip()
cores = subprocess.run(["nproc", "--all"], capture_output=True, text=True).stdout.strip()
ep = {(r["data"], r["engine"]): r for r in rs + py if r["what"] == "epoch"}
rt = next(r for r in rs if r["what"] == "runtime")["runtime"]
pyrt = next(r for r in py if r["what"] == "runtime")
print("# spl-model benchmarks\n")
prefix = f"THREADS={threads_env} " if threads_env else ""
print(f"- command: `{prefix}scripts/bench-model.sh {e_gp} {e_nl}` (release build of `crates/spl-model/examples/bench.rs`, "
      "then `crates/spl-model/bench/pytorch_bench.py` on the same descriptors)")
load = open("/proc/loadavg").read().split()[:3]
print(f"- machine: {cpu}, {cores} cores; date: {datetime.date.today().isoformat()}; load average (1, 5, 15 min) at the start of the run: "
      f"{load_start}, at the end: {' '.join(load)} "
      "(other jobs share these cores: absolute times scale with the load, ratios within one run are the comparison)")
print(f"- Rust: tch {rt['tch_version']}, libtorch {rt['libtorch_version']}, {rt['threads']} threads, denormals flushed: {rt['flush_denormals']}; "
      f"PyTorch {pyrt['torch']} eager, {pyrt['threads']} threads, `set_flush_denormal(True)`")
print("- network: SPL (env LSTM on [d;p] → SPL LSTM on [h_env;d] → linear), 512 units, TW 10, fp32, CPU, full batch Adam")
print("- descriptors: real images (Gardens Point day_right; Nordland summer 64×32 frames) as grey 128×32, "
      "8×8 patch-normalised, L2-normalised, 4,096-d; positions synthetic\n")
print("## Seconds per training epoch (mean after one warm-up epoch)\n")
print("| data | frames | windows | fast path | nn::lstm path | PyTorch eager | fast vs nn::lstm | fast vs PyTorch |")
print("|---|---|---|---|---|---|---|---|")
for data, label in [("gardens_point", "Gardens Point"), ("nordland", "Nordland 0.1 fps")]:
    f, r, p = ep[(data, "fast")], ep[(data, "reference")], ep[(data, "pytorch-eager")]
    print(f"| {label} | {f['frames']} | {f['windows']} | {f['seconds_per_epoch']:.3f} | {r['seconds_per_epoch']:.3f} | "
          f"{p['seconds_per_epoch']:.3f} | {r['seconds_per_epoch']/f['seconds_per_epoch']:.1f}× | {p['seconds_per_epoch']/f['seconds_per_epoch']:.1f}× |")
print(f"\nEpochs timed: {e_gp} (Gardens Point), {e_nl} (Nordland).\n")
print("CPU seconds per epoch of the Rust side (user + system of all its threads; with one thread the steadier "
      "measure on a shared machine, as it leaves out time spent waiting for a core):\n")
print("| data | fast path | nn::lstm path | nn::lstm / fast |")
print("|---|---|---|---|")
for data, label in [("gardens_point", "Gardens Point"), ("nordland", "Nordland 0.1 fps")]:
    f, r = ep[(data, "fast")], ep[(data, "reference")]
    if "cpu_seconds_per_epoch" in f:
        print(f"| {label} | {f['cpu_seconds_per_epoch']:.3f} | {r['cpu_seconds_per_epoch']:.3f} | "
              f"{r['cpu_seconds_per_epoch']/f['cpu_seconds_per_epoch']:.1f}× |")
print()
print("## Inference (all query frames, fast path, no gradients)\n")
print("| query frames | places | output | spl-model (s) | PyTorch eager (s) |")
print("|---|---|---|---|---|")
pinf = {r["query_frames"]: r for r in py if r["what"] == "inference"}
for r in rs:
    if r["what"] == "inference":
        p = pinf.get(r["query_frames"])
        print(f"| {r['query_frames']} | {r['places']} | {r['output']} | {r['seconds']:.2f} | {p['seconds']:.2f} |" if p else
              f"| {r['query_frames']} | {r['places']} | {r['output']} | {r['seconds']:.2f} | – |")
print("\nPaper, Table VI (i7-8700K, 6 cores): SPL 5.7 s (3,577 frames), 1 min (35,768).\n")
print("## Streaming (one frame at a time, `Streamer::push`, 3,567 places)\n")
s = next(r for r in rs if r["what"] == "streaming")["summary"]
print(f"frames {s['frames']}: mean {s['mean_ms']:.2f} ms, median {s['median_ms']:.2f} ms, p95 {s['p95_ms']:.2f} ms, max {s['max_ms']:.2f} ms")
PYEOF
if [ -s "$WORK/history" ]; then
  { echo; cat "$WORK/history"; } >> docs/benchmarks/model.md
fi
echo "wrote docs/benchmarks/model.md" >&2
