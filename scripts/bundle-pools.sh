#!/usr/bin/env bash
# Regenerates the labelling pools bundled with the explorer (www/pools/*.safetensors): pairs a
# person labels in the label tab, from the same recipes as `ddt-train data create` (data seed 2,
# so no bundled tree was trained on them), written with only the observations the pairs show
# (--compact). Each keeps its synthetic labels, which the tab hides unless asked to compare.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
source scripts/env.sh
cargo build --release -q -p ddt-train
bin="${CARGO_TARGET_DIR:-$repo/target}/release/ddt-train"
mkdir -p www/pools
"$bin" data create cartpole --seed 2 --train-pairs 300 --validation-pairs 100 --compact \
  --out www/pools/cartpole.safetensors
"$bin" data create mnist03 --seed 2 --train-pairs 240 --validation-pairs 60 --compact \
  --out www/pools/mnist-0-3.safetensors
du -ch www/pools/*.safetensors
