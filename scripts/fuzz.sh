#!/usr/bin/env bash
# make fuzz: runs each cargo-fuzz target of fuzz/ for FUZZ_SECONDS (default 600), one after
# another, with libFuzzer's limits of 1 GB of memory (-rss_limit_mb, which also caps any single
# allocation) and 1 s per input (-timeout). Each target starts from its committed seed corpus,
# fuzz/corpus/TARGET, and adds what it finds to fuzz/target/corpus/TARGET (not committed). A crash
# lands in fuzz/artifacts/TARGET/; keep it as a regression test of the reader's crate.
#
#   FUZZ_SECONDS=60 FUZZ_TARGETS="pickle npy_header" scripts/fuzz.sh
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
seconds=${FUZZ_SECONDS:-600}
targets=${FUZZ_TARGETS:-pickle npy_header ground_truth_csv positions_csv safetensors manifest}
rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz
failed=()
for t in $targets; do
    mkdir -p "target/corpus/$t"
    echo "== fuzz $t: ${seconds}s"
    if ! cargo +nightly fuzz run "$t" "target/corpus/$t" "corpus/$t" -- \
        -max_total_time="$seconds" -rss_limit_mb=1024 -timeout=1 -print_final_stats=1; then
        failed+=("$t")
    fi
done
if ((${#failed[@]})); then
    echo "fuzz: ${#failed[@]} target(s) found a crash, hang or memory blow-up: ${failed[*]} (see fuzz/artifacts/)" >&2
    exit 1
fi
echo "fuzz: every target ran ${seconds}s without a crash, hang or memory above 1 GB"
