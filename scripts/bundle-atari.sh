#!/usr/bin/env bash
# Regenerates the Atari trees and sample stacks bundled with the explorer:
#   www/trees/atari-<game>.json          depth-2 sophisticated tree, routing penalty 0.05
#   www/trees/atari-<game>-nopenalty.json the same without the penalty
#   www/samples/atari-<game>.json        8 recorded stacks spread over the demos' returns
# for Breakout and BeamRider, recorded with the real emulator (scripts/setup-atari.sh installs
# ale-py and gymnasium once). Recordings go to data/atari/ (not committed). On 2 CPU cores:
# ~20 s of recording per game, ~2.5 min per training epoch; EPOCHS (default 6) sets the epochs
# (the paper's 100 take about 4 hours per tree on CPU).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
source scripts/env.sh
bash scripts/setup-atari.sh
cargo build --release -q -p ddt-train
bin="${CARGO_TARGET_DIR:-$repo/target}/release/ddt-train"
epochs="${EPOCHS:-6}"
mkdir -p data/atari
for game in breakout beamrider; do
  data="data/atari/$game.safetensors"
  [ -f "$data" ] || "$DDT_TOOLS/venv/bin/python" -m ddt.record_atari "$game" --out "$data"
  "$bin" data samples --from "$data" --count 8 --out "www/samples/atari-$game.json"
  for penalty in 0.05 0; do
    name="atari-$game"
    [ "$penalty" = 0 ] && name="atari-$game-nopenalty"
    "$bin" train --data "$data" --penalty "$penalty" --epochs "$epochs" --seed 0 \
      --runs runs/atari --progress json --out "www/trees/$name.json"
  done
done
echo "bundled: $(ls www/trees/atari-*.json www/samples/atari-*.json | tr '\n' ' ')"
