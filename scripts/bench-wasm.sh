#!/usr/bin/env bash
# ddt-core's inference speed in headless Chromium (release wasm, +simd128): the single-state
# forward of a depth-4 MNIST tree and the single-stack forward of the paper's Atari tree (shared
# convolution against the per-node one), ROUNDS runs of shared/tests/wasm.rs's timing tests
# (default 5), each line as printed, then the spread of the medians over the runs.
#
#   bash scripts/bench-wasm.sh [ROUNDS]
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
source scripts/env.sh
rounds="${1:-5}"
out="$(mktemp)"
trap 'rm -f "$out"' EXIT
for r in $(seq "$rounds"); do
  # (wasm-bindgen-test-runner takes --include-ignored, not --ignored, and no --quiet.)
  cargo test --release -p ddt-core --target wasm32-unknown-unknown --locked --test wasm -- \
    --include-ignored --nocapture 2>&1 | grep 'wasm single-' | tee -a "$out"
done
spread() { # label, then the sed expression that extracts one number per line
  grep "$1" "$out" | sed -n "$2" | sort -g | awk -v l="$3" '{v[NR] = $1} END {
    if (NR) printf "%s: min %.3f / median %.3f / max %.3f over %d runs\n", l, v[1], v[int((NR + 1) / 2)], v[NR], NR }'
}
echo
spread "depth-4 784-input" 's/.*median \([0-9.]*\) us.*/\1/p' "depth-4 MNIST single state, us/call"
spread "Atari forward" 's/.*shared convolution median \([0-9.]*\) ms.*/\1/p' "Atari single stack, shared convolution, ms/call"
spread "Atari forward" 's/.*per-node \([0-9.]*\) ms.*/\1/p' "Atari single stack, per-node convolutions, ms/call"
spread "Atari forward" 's/.*: \([0-9.]*\)x (20.*/\1/p' "Atari per-node / shared ratio"
