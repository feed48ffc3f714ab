#!/usr/bin/env bash
# The CartPole RLHF loop grid of docs/rlhf.md: B-Pref's six teachers x three query rules x
# SEEDS agent seeds (default 10), and the no-loop baseline (the pool's tree, the same agent
# steps), all from the usual-start pool of data seed 1 (whose tree leans outwards at the edge),
# agents starting at either start; then the report (IQM with 95% bootstrap intervals, figures).
# Resumable: a finished cell is skipped, an interrupted one continues (`loop cartpole --resume`).
#
#   bash scripts/loop-grid.sh [OUT]          # OUT: runs/loop-grid; the report goes to docs/rlhf/cartpole
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
OUT=${1:-runs/loop-grid}
SEEDS=${SEEDS:-10}
REPORT=${REPORT:-docs/rlhf/cartpole}
BIN=${DDT_TRAIN:-$CARGO_TARGET_DIR/release/ddt-train}
[ -x "$BIN" ] || cargo build --release -p ddt-train
mkdir -p "$OUT"
cell() { # name, then the flags of the cell
    local name=$1 dir=$OUT/$1
    shift
    if [ -f "$dir/finished" ]; then return; fi
    local resume=()
    [ -d "$dir" ] && resume=(--resume)
    local t0=$SECONDS
    "$BIN" loop cartpole --pool-seed 1 --start both --seeds "$SEEDS" --out "$dir" "${resume[@]}" \
        --progress silent "$@" > "$dir.log" 2>&1 || { echo "cell $name failed: see $dir.log" >&2; return 1; }
    echo "$((SECONDS - t0)) s" > "$dir/finished"
    echo "cell $name: $((SECONDS - t0)) s"
}
cell none --teacher none
for teacher in oracle stochastic mistake myopic skip equal; do
    for query in random uncertain disagreement; do
        cell "$teacher-$query" --teacher "$teacher" --query "$query"
    done
done
cells=("$OUT/none")
for teacher in oracle stochastic mistake myopic skip equal; do
    for query in random uncertain disagreement; do cells+=("$OUT/$teacher-$query"); done
done
"$BIN" loop report "${cells[@]}" --out "$REPORT"
