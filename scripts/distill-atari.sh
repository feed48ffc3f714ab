#!/usr/bin/env bash
# What does the T-REX CNN reward on Breakout? Trains the T-REX CNN baseline on the recorded
# Breakout pairs and distils it into depth-2 sophisticated reward trees (routing penalty 0.05 and
# none), with their fidelity to the CNN, traces and leaf usage; everything the page
# docs/reproduction/atari-trex/README.md reports lands in that folder:
#   trex-cnn.json                 the teacher (a baseline's model.json; atari_rl.py's --model)
#   trex-cnn-metrics.csv          its training history (validation accuracy per pass)
#   distilled[-nopenalty].json    the trees (ordinary tree files, `distilled_from` in metadata)
#   distilled[-nopenalty]/        fidelity.json, traces, heatmaps, leaf usage (ddt-train explain)
#   bricks.json                   trex_bricks.py: each model's reward against the missing bricks
# and bundles the penalised tree with the explorer as www/trees/atari-breakout-trex.json.
# On 2 CPU cores: ~1 min of recording, ~20 min for the CNN's 5 passes, ~20 min per tree.
# PASSES (default 5, the paper's T-REX) and EPOCHS (default 6, as scripts/bundle-atari.sh)
# change the lengths. Runs go to runs/atari-trex/ (not committed); a finished step is kept.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
source scripts/env.sh
bash scripts/setup-atari.sh
cargo build --release -q -p ddt-train
bin="${CARGO_TARGET_DIR:-$repo/target}/release/ddt-train"
passes="${PASSES:-5}"
epochs="${EPOCHS:-6}"
out=docs/reproduction/atari-trex
runs=runs/atari-trex
data=data/atari/breakout.safetensors
mkdir -p data/atari "$out" "$runs"
[ -f "$data" ] || "$DDT_TOOLS/venv/bin/python" -m ddt.record_atari breakout --out "$data"

if [ ! -f "$out/trex-cnn.json" ]; then
  "$bin" train --data "$data" --model cnn --cnn trex --epochs "$passes" --seed 0 \
    --runs "$runs" --progress json --out "$out/trex-cnn.json"
  cnn_run="$(ls -td "$runs"/*__cnn__* | head -1)"
  cp "$cnn_run/metrics.csv" "$out/trex-cnn-metrics.csv"
fi

for penalty in 0.05 0; do
  name=distilled
  [ "$penalty" = 0 ] && name=distilled-nopenalty
  if [ ! -f "$out/$name.json" ]; then
    "$bin" distill --teacher "$out/trex-cnn.json" --data "$data" --penalty "$penalty" \
      --epochs "$epochs" --seed 0 --runs "$runs" --progress json --out "$out/$name.json"
    tree_run="$(ls -td "$runs"/*__ddt-* | head -1)"
    mkdir -p "$out/$name"
    cp "$tree_run/fidelity.json" "$out/$name/"
  fi
  "$bin" explain "$out/$name.json" --data "$data" --out "$out/$name"
done
cp "$out/distilled.json" www/trees/atari-breakout-trex.json
"$bin" eval "$out/distilled.json" --data "$data"
"$DDT_TOOLS/venv/bin/python" shared/python/examples/trex_bricks.py "$data" "$out/trex-cnn.json" \
  "$out/distilled.json" "$out/distilled-nopenalty.json" www/trees/atari-breakout.json \
  www/trees/atari-breakout-nopenalty.json --json "$out/bricks.json"
