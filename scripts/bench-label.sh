#!/usr/bin/env bash
# The label tab's training speed, natively and in headless Chromium in one run: one epoch of the
# page's tree on 100 answers of each bundled pool (viewer/tests/label_speed.rs, release builds),
# then the wasm build without SIMD for comparison (the project builds wasm with +simd128,
# .cargo/config.toml). Prints the lines and a table of wasm / native ratios.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
source scripts/env.sh
out="$(mktemp)"
trap 'rm -f "$out"' EXIT
# (wasm-bindgen-test-runner takes --include-ignored, not --ignored, and no --quiet.)
cargo test --release -q -p ddt-viewer --test label_speed -- --ignored --nocapture 2>&1 | grep 'label-bench' | tee -a "$out"
cargo test --release -p ddt-viewer --test label_speed --target wasm32-unknown-unknown -- --include-ignored --nocapture 2>&1 | grep 'label-bench' | tee -a "$out"
# The same without SIMD (RUSTFLAGS replaces the config's rustflags; its own target directory
# keeps the main build's artefacts).
CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$repo/target}/no-simd" RUSTFLAGS="" \
  cargo test --release -p ddt-viewer --test label_speed --target wasm32-unknown-unknown -- --include-ignored --nocapture 2>&1 \
  | grep 'label-bench' | sed 's/label-bench wasm/label-bench wasm-no-simd/' | tee -a "$out"
echo
echo "| pool | native | wasm (simd128) | wasm without SIMD | wasm / native |"
echo "|---|---|---|---|---|"
for pool in cartpole mnist-0-3; do
  n=$(grep "native $pool:" "$out" | grep -Eo '[0-9.]+ ms' | cut -d' ' -f1)
  w=$(grep "wasm $pool:" "$out" | grep -Eo '[0-9.]+ ms' | cut -d' ' -f1)
  s=$(grep "wasm-no-simd $pool:" "$out" | grep -Eo '[0-9.]+ ms' | cut -d' ' -f1)
  echo "| $pool | $n ms | $w ms | $s ms | $(awk -v a="$w" -v b="$n" 'BEGIN { printf "%.1f", a / b }') |"
done
